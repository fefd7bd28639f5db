#pragma once
// The tclf CAN protocol: message table, codec, E2E protection. Include this one header.
#include "tclf/protocol/codec.hpp"
#include "tclf/protocol/crc.hpp"
#include "tclf/protocol/e2e.hpp"
#include "tclf/protocol/messages.hpp"
