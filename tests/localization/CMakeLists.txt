# PoseCorrector: the refusal reasons, the latency composition, blending and the history's ring.
tclf_add_gtest(test_pose_corrector.cpp LINKLIBS tclf_localization LABELS firmware)
