# The drive-profile seam (drive_profile.hpp) and one library per profile:
#   tclf   the native message set (tclf.dbc)
#   cia402 CANopen CiA 301 + CiA 402 (NMT master, SDO client, PDOs, SYNC producer)
#   odrive ODrive CANSimple (firmware 0.5 / 0.6)
# tclf_drive_profiles holds the variant of all of them, chosen by [drive] profile.
tclf_add_library(tclf_drive STATIC src/drive_profile.cpp src/drive_rules.cpp)
target_include_directories(tclf_drive PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_drive PUBLIC tclf_hal tclf_config)
tclf_add_subdirectories(tclf cia402 odrive)

tclf_add_library(tclf_drive_profiles STATIC src/profiles.cpp)
target_link_libraries(tclf_drive_profiles PUBLIC tclf_drive tclf_drive_tclf tclf_drive_cia402
                                                  tclf_drive_odrive)
