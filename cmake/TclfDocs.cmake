# The documents whose generated blocks (<!-- NAME: begin ... --> / <!-- NAME: end -->) the doc
# checks compare with their generators, and the files that read a block (tclf-cia402-doc
# --example, test_cia402_config_table, test_cia402_dcf.py). A block moves with its section: change
# the path here and nowhere else.
set(TCLF_DOC_CONFIGURATION ${PROJECT_SOURCE_DIR}/docs/configuration.md)  # config-table
set(TCLF_DOC_PROTOCOL ${PROJECT_SOURCE_DIR}/docs/protocol.md)  # message table, fault-table, reason-table
set(TCLF_DOC_DEPLOY ${PROJECT_SOURCE_DIR}/docs/deploy.md)  # exit-status-table
set(TCLF_DOC_ROS2 ${PROJECT_SOURCE_DIR}/docs/ros2.md)  # ros2-topic-table
set(TCLF_DOC_CIA402 ${PROJECT_SOURCE_DIR}/docs/drives/cia402.md)  # cia402-sdo-table, -drive-example
set(TCLF_DOC_ODRIVE ${PROJECT_SOURCE_DIR}/docs/drives/odrive.md)  # odrive-setup-0.5, -0.6
set(TCLF_DOC_BENCHMARKS ${PROJECT_SOURCE_DIR}/docs/results/benchmarks.md)  # bench:cost, ...
set(TCLF_DOC_ENVELOPE_CHECK ${PROJECT_SOURCE_DIR}/README.md)  # bench:envelope (tclf-envelope-check)
