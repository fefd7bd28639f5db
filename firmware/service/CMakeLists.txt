# tclf_service: the controller as a systemd service. sd_notify(3) through libsystemd (READY=1,
# WATCHDOG=1, STATUS=, STOPPING=1) from a watchdog thread that pets only while the loop meets its
# deadlines, and log lines with sd-daemon(3) "<N>" priority prefixes when stderr is the journal
# ($JOURNAL_STREAM).
# libsystemd: Debian libsystemd-dev; in a cross build the target's, libsystemd-dev:arm64 / :armhf
# through multiarch (tools/lib/deps.sh), whose .pc file the toolchain's PKG_CONFIG_LIBDIR finds.
# Its library is in /usr/lib/<triplet>, outside the toolchain's find root (the cross root
# /usr/aarch64-linux-gnu): looked up at pkg-config's own libdir, not re-rooted.
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TCLF_LIBSYSTEMD REQUIRED libsystemd)
find_library(TCLF_LIBSYSTEMD_LIBRARY systemd HINTS ${TCLF_LIBSYSTEMD_LIBRARY_DIRS}
             NO_CMAKE_FIND_ROOT_PATH REQUIRED)
tclf_add_library(tclf_service STATIC src/service_notify.cpp src/service_log.cpp)
target_include_directories(tclf_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(tclf_service SYSTEM PRIVATE ${TCLF_LIBSYSTEMD_INCLUDE_DIRS})
target_link_libraries(tclf_service PUBLIC tclf_loop tclf_hal Threads::Threads
                      PRIVATE ${TCLF_LIBSYSTEMD_LIBRARY})
