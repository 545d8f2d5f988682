# cmake/packaging.cmake: the Debian package tau-controller (CPack, DEB generator).
#
#   tools/package [OUTDIR]          configure with the prefix /usr, build, cpack, lintian
#   cpack --config BUILD/CPackConfig.cmake -B OUTDIR     the same by hand, after
#                                   cmake -S . -B BUILD -DCMAKE_INSTALL_PREFIX=/usr ... and a build
#
# The package holds what the install() rules install (binaries in /usr/bin, the units in
# /usr/lib/systemd/system, /usr/lib/sysusers.d/tau-controller.conf, /etc/tau/controller.toml and
# cyclonedds.xml, the reference geometry in /usr/share/tau, the README and the networkd and
# drop-in examples in /usr/share/doc/tau-controller), plus the Debian copyright and changelog.
# Its dependencies are computed by dpkg-shlibdeps from the binaries, not listed by hand; only
# systemd (systemd-sysusers in postinst) is named.

set(TAU_PACKAGE_MAINTAINER
    "Taucontroller maintainers <maintainers@users.noreply.taucontroller.example>"
    CACHE STRING "Maintainer: field of the tau-controller .deb")
set(TAU_PACKAGE_RELEASE 1 CACHE STRING "Debian revision of the tau-controller .deb")

set(tau_deb_dir ${PROJECT_SOURCE_DIR}/systemd/debian)
set(tau_deb_build ${CMAKE_CURRENT_BINARY_DIR}/debian)
set(tau_deb_version ${PROJECT_VERSION}-${TAU_PACKAGE_RELEASE})

# /usr/share/doc/tau-controller: copyright (Debian policy 12.5) and changelog.Debian.gz (12.7);
# gzip -n and SOURCE_DATE_EPOCH (tools/package sets it from the last commit) keep it reproducible.
string(TIMESTAMP tau_deb_date "%a, %d %b %Y %H:%M:%S +0000" UTC)
file(MAKE_DIRECTORY ${tau_deb_build})
file(WRITE ${tau_deb_build}/changelog.Debian
"tau-controller (${tau_deb_version}) unstable; urgency=medium

  * Built from the TAU controller sources (CPack, cmake/packaging.cmake).

 -- ${TAU_PACKAGE_MAINTAINER}  ${tau_deb_date}
")
execute_process(COMMAND gzip -9 -n -c
                INPUT_FILE ${tau_deb_build}/changelog.Debian
                OUTPUT_FILE ${tau_deb_build}/changelog.Debian.gz
                COMMAND_ERROR_IS_FATAL ANY)
install(FILES ${tau_deb_dir}/copyright ${tau_deb_build}/changelog.Debian.gz
        DESTINATION ${TAU_DOC_DIR})
install(FILES ${tau_deb_dir}/lintian-overrides DESTINATION ${CMAKE_INSTALL_DATAROOTDIR}/lintian/overrides
        RENAME tau-controller)

# The configuration files an administrator edits: dpkg keeps their changes on upgrade.
file(WRITE ${tau_deb_build}/conffiles
     "${CMAKE_INSTALL_FULL_SYSCONFDIR}/tau/controller.toml\n"
     "${CMAKE_INSTALL_FULL_SYSCONFDIR}/tau/cyclonedds.xml\n")

# Manual pages from the programs' --help (help2man), for the package (tools/package sets the
# option); /usr/share/man/man1/PROGRAM.1.gz.
option(TAU_BUILD_MAN_PAGES "Make man pages of the programs with help2man (for the package)" OFF)
if(TAU_BUILD_MAN_PAGES)
  find_program(TAU_HELP2MAN help2man REQUIRED)
  set(tau_man_pages)
  foreach(entry "tau-controller|real-time controller service of the TAU robot"
                "tau-cell|command a TAU robot controller over DDS"
                "tau-kin|kinematics of the TAU robot"
                "tau-calib|calibration and compensation of a TAU robot"
                "tau-fake-drive|simulated CiA 402 servo drives on a SocketCAN interface")
    string(REPLACE "|" ";" entry "${entry}")
    list(GET entry 0 prog)
    list(GET entry 1 what)
    set(page ${tau_deb_build}/man/${prog}.1.gz)
    add_custom_command(OUTPUT ${page}
      COMMAND ${TAU_HELP2MAN} --no-info --no-discard-stderr --version-string=${PROJECT_VERSION}
              "--name=${what}" --output=${tau_deb_build}/man/${prog}.1 $<TARGET_FILE:${prog}>
      COMMAND gzip -9 -n -f ${tau_deb_build}/man/${prog}.1
      DEPENDS ${prog}
      COMMENT "help2man ${prog}"
      VERBATIM)
    list(APPEND tau_man_pages ${page})
  endforeach()
  # tau-dds-certs is a script (tools/dds-certs): its page from its --help the same way.
  set(page ${tau_deb_build}/man/tau-dds-certs.1.gz)
  add_custom_command(OUTPUT ${page}
    COMMAND ${TAU_HELP2MAN} --no-info --no-discard-stderr --version-string=${PROJECT_VERSION}
            "--name=make the DDS Security CA, identities and signed permissions of a TAU cell"
            --output=${tau_deb_build}/man/tau-dds-certs.1 ${PROJECT_SOURCE_DIR}/tools/dds-certs
    COMMAND gzip -9 -n -f ${tau_deb_build}/man/tau-dds-certs.1
    DEPENDS ${PROJECT_SOURCE_DIR}/tools/dds-certs
    COMMENT "help2man tau-dds-certs"
    VERBATIM)
  list(APPEND tau_man_pages ${page})
  file(MAKE_DIRECTORY ${tau_deb_build}/man)
  add_custom_target(tau_man_pages ALL DEPENDS ${tau_man_pages})
  install(FILES ${tau_man_pages} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME tau-controller)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "${TAU_PACKAGE_MAINTAINER}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "real-time controller of the TAU parallel robot")
set(CPACK_PACKAGE_DESCRIPTION
"tau-controller runs the TAU robot, a 3-DOF parallel robot: closed-form
kinematics with calibrated error compensation, three CANopen CiA 402 servo
drives over SocketCAN (cyclic synchronous position) and a cell interface over
Cyclone DDS. It runs as the systemd service tau-controller.service, in real
time (SCHED_FIFO, locked memory) granted by resource limits, without
capabilities.

Also: tau-cell (cell-controller command line), tau-kin (kinematics),
tau-calib (calibration), tau-fake-drive (simulated drives, with
tau-fake-drive@.service).")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_RELEASE ${TAU_PACKAGE_RELEASE})
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "${TAU_PACKAGE_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${tau_deb_build}/conffiles ${tau_deb_dir}/postinst ${tau_deb_dir}/prerm ${tau_deb_dir}/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
# No source package: the sources are the git repository.
set(CPACK_SOURCE_GENERATOR "")

# The unit names /usr/bin and /etc/tau: a package from another prefix would not run.
file(WRITE ${tau_deb_build}/cpack-project-config.cmake
"if(NOT \"${CMAKE_INSTALL_PREFIX}\" STREQUAL \"/usr\")
  message(FATAL_ERROR \"tau-controller .deb: configure with -DCMAKE_INSTALL_PREFIX=/usr (tools/package does), not ${CMAKE_INSTALL_PREFIX}\")
endif()
")
set(CPACK_PROJECT_CONFIG_FILE ${tau_deb_build}/cpack-project-config.cmake)

include(CPack)
