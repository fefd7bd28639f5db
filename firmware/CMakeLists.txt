# The controller application and its modules. Each module is its own library so tests link only
# what they exercise.
tclf_add_subdirectories(version protocol odometry localization state_machine config drive bootstrap telemetry reference loop
                        service app)
if(TCLF_WITH_DDS)
  tclf_add_subdirectories(ros2)  # the ROS 2 DDS transport library (docs/ros2.md)
endif()
