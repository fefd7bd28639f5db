# The simulated drives (tools/drive_sim) against golden frames computed by hand from the specs.
tclf_add_gtest(test_odrive_axis.cpp LINKLIBS tclf_odrive_axis_sim tclf_test_alloc_counter
               LABELS sim)
tclf_add_gtest(test_cia402_slave.cpp LINKLIBS tclf_cia402_slave tclf_test_alloc_counter
               LABELS sim)
# The firmware's CiA 402 profile against the simulated drive (written independently; see the file).
tclf_add_gtest(test_cia402_interop.cpp LINKLIBS tclf_cia402_slave tclf_drive_cia402 LABELS sim)
# The lifecycle as the loop's read and write stages drive it, against the simulated drives.
tclf_add_gtest(test_cia402_loop_lifecycle.cpp
               LINKLIBS tclf_cia402_slave tclf_drive_profiles tclf_loop tclf_hal_virtual LABELS sim)
