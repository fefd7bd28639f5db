# The Debian packages (cmake/TclfPackage.cmake): package_build makes them with cpack,
# package_lintian checks them (lintian --pedantic, the file list, the conffile, the unit's user
# and program), package_installed_vcan runs the installed controller on vcan0 (tools/with-vcan).
# Native builds; tools/ci/cross.sh runs the two scripts on the aarch64 build itself.
if(CMAKE_CROSSCOMPILING)
  return()
endif()
add_test(NAME package_build COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/build_package.sh ${CMAKE_BINARY_DIR})
set_tests_properties(package_build PROPERTIES LABELS package TIMEOUT 900 FIXTURES_SETUP tclf_deb
                                              RESOURCE_LOCK tclf_package_dir)
add_test(NAME package_lintian COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_package.sh ${CMAKE_BINARY_DIR})
set_tests_properties(package_lintian PROPERTIES LABELS package TIMEOUT 120
                                                FIXTURES_REQUIRED tclf_deb
                                                RESOURCE_LOCK tclf_package_dir)
add_test(NAME package_installed_vcan
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/installed_vcan.sh ${CMAKE_BINARY_DIR})
# In CI the ctest package_build runs beside the vcan stage (tools/test.sh): after hil_scenarios,
# the longest vcan test, the package is long made (without one, installed_vcan.sh makes it in
# the guest, which took 107 s). In one ctest run of everything, after package_build.
set_tests_properties(package_installed_vcan PROPERTIES LABELS vcan TIMEOUT 300 SKIP_RETURN_CODE 77
                                                       RESOURCE_LOCK tclf_package_dir
                                                       DEPENDS "package_build;hil_scenarios")
