tclf_add_subdirectories(reproduce_paper drive_sim robot_sim sil supervisor bench estimate_region)
if(TCLF_WITH_DDS)
  tclf_add_subdirectories(nav)  # tclf-nav, the DDS client (docs/ros2.md)
endif()
