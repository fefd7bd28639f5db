# Firmware unit tests. Tests whose dependencies are written by others are added once those
# targets exist.
tclf_add_gtest(test_odometry.cpp LINKLIBS tclf_odometry LABELS firmware)
tclf_add_gtest(test_state_machine.cpp LINKLIBS tclf_state_machine LABELS firmware)
if(TARGET tclf_config)
  tclf_add_gtest(test_config.cpp LINKLIBS tclf_config LABELS firmware)
  target_compile_definitions(test_config PRIVATE
    TCLF_DEPLOY_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../../firmware/deploy")
endif()
if(TARGET tclf_telemetry)
  tclf_add_gtest(test_telemetry.cpp LINKLIBS tclf_telemetry LABELS firmware)
endif()
if(TARGET tclf_loop AND TARGET tclf_hal_virtual)
  tclf_add_gtest(test_loop.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
  if(TARGET tclf_test_alloc_counter)
    tclf_add_gtest(test_loop_no_allocation.cpp
                   LINKLIBS tclf_loop tclf_hal_virtual tclf_test_alloc_counter LABELS firmware)
  endif()
endif()
