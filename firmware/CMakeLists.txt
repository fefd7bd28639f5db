# The controller application and its modules. Each module is its own library so tests link only
# what they exercise.
tclf_add_subdirectories(version protocol odometry localization state_machine config drive bootstrap telemetry reference loop
                        service app)
