# The simulated wheelchair (model, CAN node, [sim] config) and the SIL runner. They live in
# tools/ (robot_sim, sil): tests/CMakeLists.txt adds this folder only with TCLF_BUILD_TOOLS.
tclf_add_gtest(test_wheelchair_model.cpp LINKLIBS tclf_wheelchair_model LABELS sim)
tclf_add_gtest(test_robot_sim_node.cpp LINKLIBS tclf_robot_sim tclf_hal_virtual LABELS sim)
tclf_add_gtest(test_robot_sim_profiles.cpp LINKLIBS tclf_robot_sim tclf_hal_virtual LABELS sim)
tclf_add_gtest(test_sim_config_schema.cpp LINKLIBS tclf_robot_sim tclf_config LABELS sim)
tclf_add_gtest(test_sim_localizer.cpp LINKLIBS tclf_robot_sim tclf_config LABELS sim)
tclf_add_gtest(test_sil.cpp LINKLIBS tclf_sil tclf_bootstrap tclf_protocol LABELS sim
               DEFINITIONS TCLF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tclf_add_gtest(test_sil_limits.cpp LINKLIBS tclf_sil LABELS sim
               DEFINITIONS TCLF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# [localization] against the simulated localizer: scenario localized with and without it.
tclf_add_gtest(test_sil_localization.cpp LINKLIBS tclf_sil LABELS sim
               DEFINITIONS TCLF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tclf_add_gtest(test_sil_drive_faults.cpp LINKLIBS tclf_loop tclf_bootstrap tclf_config tclf_robot_sim tclf_hal_virtual
               tclf_protocol LABELS sim DEFINITIONS TCLF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tclf_add_gtest(test_sil_mission.cpp LINKLIBS tclf_sil LABELS sim
               DEFINITIONS TCLF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
