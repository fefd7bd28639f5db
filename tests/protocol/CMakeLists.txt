tclf_add_gtest(test_protocol_crc.cpp LINKLIBS tclf_protocol)
tclf_add_gtest(test_protocol_codec.cpp LINKLIBS tclf_protocol)
tclf_add_gtest(test_protocol_e2e.cpp LINKLIBS tclf_protocol)
tclf_add_gtest(test_protocol_dbc.cpp LINKLIBS tclf_protocol_doc
               DEFINITIONS TCLF_PROTOCOL_DBC="${PROJECT_SOURCE_DIR}/firmware/protocol/tclf.dbc")
tclf_add_gtest(test_protocol_can_utils.cpp LINKLIBS tclf_protocol LABELS vcan)

# The DBC read by an independent decoder (tools/dbc/tclf_candump_decode.py, stdlib Python).
if(EXISTS /usr/bin/python3 AND NOT CMAKE_CROSSCOMPILING)  # runs the generator on the host
  add_test(NAME test_protocol_dbc_python
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_candump_decode.sh
                   $<TARGET_FILE:tclf_protocol_doc_tool> ${PROJECT_SOURCE_DIR})
endif()

# The protocol table of docs/protocol.md is the generator's, so it cannot drift from the codec
# and the DBC.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME protocol_readme_table
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_readme_table.sh
                   $<TARGET_FILE:tclf_protocol_doc_tool> ${TCLF_DOC_PROTOCOL})
  set_tests_properties(protocol_readme_table PROPERTIES LABELS protocol)
  # ... and so is its fault table (kFaultTable, tclf-protocol-doc --faults-markdown).
  add_test(NAME fault_readme_table
           COMMAND ${PROJECT_SOURCE_DIR}/tests/support/check_readme_section.sh
                   ${TCLF_DOC_PROTOCOL} fault-table
                   $<TARGET_FILE:tclf_protocol_doc_tool> --faults-markdown)
  set_tests_properties(fault_readme_table PROPERTIES LABELS protocol)
  # ... and its refusal table (kReferenceReasons, tclf-protocol-doc --reasons-markdown).
  add_test(NAME reason_readme_table
           COMMAND ${PROJECT_SOURCE_DIR}/tests/support/check_readme_section.sh
                   ${TCLF_DOC_PROTOCOL} reason-table
                   $<TARGET_FILE:tclf_protocol_doc_tool> --reasons-markdown)
  set_tests_properties(reason_readme_table PROPERTIES LABELS protocol)
endif()
