#pragma once
// Generators of the DBC and the Markdown protocol table from kMessages (host tools and tests
// only: these use std::string and are not linked into the firmware).
#include <string>

namespace tclf::protocol {

// The full text of firmware/protocol/tclf.dbc.
std::string generate_dbc();

// The protocol table of docs/protocol.md: one table of messages, then one table of signals per
// message.
std::string generate_markdown();

// The fault table of docs/protocol.md: one row per kFaultTable row (bits, bus signal, reaction,
// reset).
std::string generate_fault_markdown();

// The refusal table of docs/protocol.md: one row per kReferenceReasons row (the code
// ReferenceStatus.last_refusal carries, its name and what the sender does about it).
std::string generate_reason_markdown();

}  // namespace tclf::protocol
