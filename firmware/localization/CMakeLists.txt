# tclf_localization: map-frame pose corrections from a localizer on top of wheel odometry
# (PoseCorrector: the odometry history, the latency composition, gating and blending) and their
# hand-off from the localizer's thread to the loop (CorrectionChannel, on reference's
# SlotExchange).
tclf_add_library(tclf_localization STATIC src/pose_corrector.cpp src/correction_channel.cpp
                                            src/localization_config.cpp)
add_library(tclf::localization ALIAS tclf_localization)
target_include_directories(tclf_localization PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# reference: slot_exchange.hpp (header only); config: [localization] (localization_config.hpp);
# protocol: the refusals' names (the bus's value table).
target_link_libraries(tclf_localization PUBLIC tclf_reference tclf_config tclf_protocol tclf_odometry
                                              tclf_core)
