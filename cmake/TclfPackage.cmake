# Install rules and the Debian packages (CPack DEB), for the build's target architecture:
#   tclf        (arch): tclf-controller, tclf-supervisor, tclf-odrive-setup, tclf-estimate-region
#                 (when built), their man pages, the systemd unit, the sysusers.d file, the udev rule
#                 for /dev/cpu_dma_latency, the systemd-networkd file for can0 and the config
#                 /etc/tclf/wheelchair.toml (a conffile).
#   tclf-tools  (all):  the DBCs (/usr/share/tclf/dbc) and the candump decoders
#                 (/usr/share/tclf/tools, run as /usr/bin/tclf-*-candump-decode), their man pages.
# Build:  cmake --build BUILD --target tclf_package_inputs && cpack --config BUILD/CPackConfig.cmake
# (tests/package/ does it and runs lintian; docs/deploy-package.md says how to install).
# Man pages come from each program's --help and --version through help2man (Debian package
# help2man), run at build time; in a cross build through CMAKE_CROSSCOMPILING_EMULATOR.
include(GNUInstallDirs)
# `install` and cpack's preinstall step build only what is installed (tclf_package_inputs), not
# every test of the tree.
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)

set(TCLF_PACKAGE_MAINTAINER "tclf developers <tclf-dev@users.noreply.github.com>"
    CACHE STRING "Maintainer field of the Debian packages")
set(TCLF_DEB_RELEASE 1)
set(TCLF_DEB_VERSION "${PROJECT_VERSION}-${TCLF_DEB_RELEASE}")
set(tclf_deploy ${PROJECT_SOURCE_DIR}/firmware/deploy)
set(tclf_pkg_dir ${CMAKE_BINARY_DIR}/package-files)

# --- what each package holds ---------------------------------------------------------------------
set(tclf_packaged_programs tclf_controller tclf_supervisor_tool tclf_odrive_setup_tool
                           tclf-estimate-region)
set(tclf_packaged_targets)
foreach(target ${tclf_packaged_programs})
  if(TARGET ${target})
    list(APPEND tclf_packaged_targets ${target})
  endif()
endforeach()
install(TARGETS ${tclf_packaged_targets} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        COMPONENT controller)
# Debian's paths (not GNUInstallDirs' /usr/lib): what systemd, udev and lintian look in.
install(FILES ${tclf_deploy}/tclf-controller.service DESTINATION /lib/systemd/system
        COMPONENT controller)
install(FILES ${tclf_deploy}/80-tclf-can0.network DESTINATION /lib/systemd/network
        COMPONENT controller)
install(FILES ${tclf_deploy}/60-tclf-cpu-dma-latency.rules DESTINATION /lib/udev/rules.d
        COMPONENT controller)
install(FILES ${tclf_deploy}/tclf.sysusers DESTINATION ${CMAKE_INSTALL_LIBDIR}/sysusers.d
        RENAME tclf.conf COMPONENT controller)
install(FILES ${tclf_deploy}/wheelchair.toml ${tclf_deploy}/cyclonedds-robot.xml DESTINATION /etc/tclf
        COMPONENT controller)
install(FILES ${PROJECT_SOURCE_DIR}/docs/deploy-package.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/tclf COMPONENT controller)

set(tclf_dbc_scripts tclf_candump_decode odrive_candump_decode canopen_candump_decode)
set(tclf_dbc_commands tclf-candump-decode tclf-odrive-candump-decode tclf-canopen-candump-decode)
install(FILES ${PROJECT_SOURCE_DIR}/firmware/protocol/tclf.dbc
              ${PROJECT_SOURCE_DIR}/tools/dbc/odrive_cansimple_fw0_5.dbc
              ${PROJECT_SOURCE_DIR}/tools/dbc/odrive_cansimple_fw0_6.dbc
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tclf/dbc COMPONENT tools)
# The decoders import each other from their own folder (sys.path[0] is the script's real folder,
# also when run through the /usr/bin symlink); the module is not a command.
install(FILES ${PROJECT_SOURCE_DIR}/tools/dbc/odrive_cansimple_dbc.py
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tclf/tools COMPONENT tools)
file(MAKE_DIRECTORY ${tclf_pkg_dir}/bin ${tclf_pkg_dir}/run)
foreach(script command IN ZIP_LISTS tclf_dbc_scripts tclf_dbc_commands)
  install(PROGRAMS ${PROJECT_SOURCE_DIR}/tools/dbc/${script}.py
          DESTINATION ${CMAKE_INSTALL_DATADIR}/tclf/tools COMPONENT tools)
  file(CREATE_LINK ../share/tclf/tools/${script}.py ${tclf_pkg_dir}/bin/${command} SYMBOLIC)
  install(FILES ${tclf_pkg_dir}/bin/${command} DESTINATION ${CMAKE_INSTALL_BINDIR}
          COMPONENT tools)
endforeach()

# --- man pages (help2man) ------------------------------------------------------------------------
find_program(TCLF_HELP2MAN help2man)
find_program(TCLF_GZIP gzip REQUIRED)
add_custom_target(tclf_man_pages)
set(tclf_man_dir ${tclf_pkg_dir}/man1)
file(MAKE_DIRECTORY ${tclf_man_dir})
# tclf_man_page(NAME COMPONENT DESCRIPTION COMMAND...): NAME.1.gz from `COMMAND --help` and
# `COMMAND --version`; DEPENDS the rest.
function(tclf_man_page name component description)
  cmake_parse_arguments(PARSE_ARGV 3 arg "" "" "COMMAND;DEPENDS;EXTRA")
  set(page ${tclf_man_dir}/${name}.1)
  add_custom_command(
    OUTPUT ${page}.gz
    COMMAND ${TCLF_HELP2MAN} --no-info --no-discard-stderr --section 1 --name ${description}
            ${arg_EXTRA} --output ${page} "${arg_COMMAND}"
    COMMAND ${TCLF_GZIP} -9nf ${page}
    DEPENDS ${arg_DEPENDS} VERBATIM
    COMMENT "help2man ${name}")
  add_custom_target(tclf_man_${name} DEPENDS ${page}.gz)
  add_dependencies(tclf_man_pages tclf_man_${name})
  install(FILES ${page}.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man1 COMPONENT ${component})
endfunction()

if(TCLF_HELP2MAN)
  set(tclf_descriptions
      tclf_controller "real-time trajectory-tracking controller of the tclf wheelchair"
      tclf_supervisor_tool "send tclf SupervisorCommands and show the controller's status"
      tclf_odrive_setup_tool "print the odrivetool commands that set ODrive axes up for a tclf config"
      tclf-estimate-region "estimate and certify the region W of a tclf config")
  # help2man runs the program through a shell (`PROGRAM --help`): in a cross build the emulator
  # goes in front, one string.
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR " " tclf_emulator)
  while(tclf_descriptions)
    list(POP_FRONT tclf_descriptions target description)
    if(TARGET ${target})
      get_target_property(name ${target} OUTPUT_NAME)
      if(NOT name)
        set(name ${target})
      endif()
      string(STRIP "${tclf_emulator} $<TARGET_FILE:${target}>" command)
      tclf_man_page(${name} controller "${description}" COMMAND "${command}" DEPENDS ${target})
    endif()
  endwhile()
  set(tclf_dbc_descriptions
      "decode candump output with the tclf DBC"
      "decode ODrive CANSimple frames in candump output"
      "decode CANopen (CiA 301/402) frames in candump output")
  find_package(Python3 COMPONENTS Interpreter)
  foreach(script command description IN ZIP_LISTS tclf_dbc_scripts tclf_dbc_commands
                                                  tclf_dbc_descriptions)
    # Run through a link of the command's name, as installed, so the page is titled by it.
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/tools/dbc/${script}.py ${tclf_pkg_dir}/run/${command}
         SYMBOLIC)
    tclf_man_page(${command} tools "${description}" COMMAND ${tclf_pkg_dir}/run/${command}
                  DEPENDS ${PROJECT_SOURCE_DIR}/tools/dbc/${script}.py
                  EXTRA --version-string=${PROJECT_VERSION})
  endforeach()
else()
  message(WARNING "tclf: help2man not found (Debian package help2man): the packages get no man "
                  "pages and the package tests fail")
endif()

# The packaged programs, one a line, for tests/package/check_package.sh.
set(tclf_program_names)
foreach(target ${tclf_packaged_targets})
  get_target_property(name ${target} OUTPUT_NAME)
  list(APPEND tclf_program_names $<IF:$<BOOL:${name}>,${name},${target}>)
endforeach()
list(JOIN tclf_program_names "\n" tclf_program_lines)
file(GENERATE OUTPUT ${tclf_pkg_dir}/programs.txt CONTENT "${tclf_program_lines}\n")

# Everything the packages install, built: cpack installs but does not build.
add_custom_target(tclf_package_inputs DEPENDS ${tclf_packaged_targets})
add_dependencies(tclf_package_inputs tclf_man_pages)

# --- Debian documentation files -------------------------------------------------------------------
set(TCLF_DEB_MAINTAINER "${TCLF_PACKAGE_MAINTAINER}")
# The changelog's date: the commit's, so that a rebuild of one commit gives the same file.
execute_process(COMMAND git -C ${PROJECT_SOURCE_DIR} log -1 --format=%cD
                OUTPUT_VARIABLE TCLF_DEB_DATE OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE tclf_git_status ERROR_QUIET)
if(NOT tclf_git_status EQUAL 0 OR NOT TCLF_DEB_DATE)
  set(TCLF_DEB_DATE "Thu, 01 Jan 1970 00:00:00 +0000")
endif()
foreach(package controller tools)
  if(package STREQUAL controller)
    set(TCLF_DEB_PACKAGE tclf)
  else()
    set(TCLF_DEB_PACKAGE tclf-tools)
  endif()
  set(doc ${tclf_pkg_dir}/doc/${TCLF_DEB_PACKAGE})
  configure_file(${tclf_deploy}/debian/changelog.in ${doc}/changelog.Debian @ONLY)
  execute_process(COMMAND ${TCLF_GZIP} -9nf ${doc}/changelog.Debian)
  install(FILES ${doc}/changelog.Debian.gz ${tclf_deploy}/debian/copyright
          DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/${TCLF_DEB_PACKAGE} COMPONENT ${package})
  install(FILES ${tclf_deploy}/debian/${TCLF_DEB_PACKAGE}.lintian-overrides
          DESTINATION ${CMAKE_INSTALL_DATADIR}/lintian/overrides RENAME ${TCLF_DEB_PACKAGE}
          COMPONENT ${package} OPTIONAL)
endforeach()

# --- CPack ----------------------------------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME tclf)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "${TCLF_PACKAGE_MAINTAINER}")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/package)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL controller tools)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_RELEASE ${TCLF_DEB_RELEASE})
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_COMPRESSION_TYPE xz)

set(CPACK_DEBIAN_CONTROLLER_PACKAGE_NAME tclf)
set(CPACK_COMPONENT_CONTROLLER_DESCRIPTION
    "wheelchair trajectory-tracking controller under convex input constraints
tclf-controller makes a differential-drive electric wheelchair follow a
trajectory without ever commanding a velocity outside the chair's convex input
limits (Satoh 2024, TCLF controller), over SocketCAN. With tclf-supervisor
(enable, reset, e-stop, status), tclf-odrive-setup and tclf-estimate-region
(the certified region W of a config), the systemd unit, a systemd-networkd file
for can0 and the configuration /etc/tclf/wheelchair.toml.")
set(CPACK_DEBIAN_CONTROLLER_PACKAGE_CONTROL_EXTRA
    ${tclf_deploy}/debian/conffiles ${tclf_deploy}/debian/postinst ${tclf_deploy}/debian/prerm
    ${tclf_deploy}/debian/postrm)
set(CPACK_DEBIAN_CONTROLLER_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_DEBIAN_CONTROLLER_PACKAGE_RECOMMENDS "systemd, tclf-tools")
# dpkg-shlibdeps reads the libraries' dpkg records, which a cross build does not have (Debian's
# cross toolchain puts the target's libraries in /usr/aarch64-linux-gnu without them): there the
# dependencies are the ones dpkg-shlibdeps gives natively, spelled out (libsystemd0: sd_notify(3)
# and sd_watchdog_enabled(3) of firmware/service, symbols old enough that its symbols file asks
# for no version). tests/package/check_package.sh checks both for libsystemd0.
if(CMAKE_CROSSCOMPILING)
  if(CMAKE_SYSTEM_PROCESSOR STREQUAL aarch64)
    set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE arm64)
  elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
    set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE armhf)
  endif()
  set(CPACK_DEBIAN_CONTROLLER_PACKAGE_DEPENDS
      "libc6 (>= 2.34), libgcc-s1 (>= 3.0), libstdc++6 (>= 12), libsystemd0${TCLF_DEB_EXTRA_DEPENDS}")
else()
  set(CPACK_DEBIAN_CONTROLLER_PACKAGE_SHLIBDEPS ON)
endif()

set(CPACK_DEBIAN_TOOLS_PACKAGE_NAME tclf-tools)
set(CPACK_DEBIAN_TOOLS_PACKAGE_ARCHITECTURE all)
set(CPACK_DEBIAN_TOOLS_PACKAGE_DEPENDS python3)
set(CPACK_COMPONENT_TOOLS_DESCRIPTION
    "CAN database files and candump decoders for tclf
The DBCs of the tclf controller's own messages and of the ODrive CANSimple
protocol (firmware 0.5 and 0.6), and decoders of candump output for the tclf,
ODrive CANSimple and CANopen (CiA 301/402) frames: tclf-candump-decode,
tclf-odrive-candump-decode, tclf-canopen-candump-decode.")
include(CPack)
