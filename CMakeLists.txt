cmake_minimum_required(VERSION 3.25)
project(tau VERSION 0.1.0 DESCRIPTION "TAU robot real-time controller" LANGUAGES C CXX)

# ---- options ------------------------------------------------------------------------------
set(TAU_SANITIZER "" CACHE STRING "Sanitizers for our targets, e.g. address,undefined or thread")
option(TAU_CLANG_TIDY "Run clang-tidy on our targets while building" OFF)
option(TAU_BUILD_TESTS "Build the tests" ON)
option(TAU_BUILD_BENCHMARKS "Build the Google Benchmark binaries" ON)
# libFuzzer targets (tests/fuzz, clang only; the `fuzz` preset). Without it the same targets are
# built as plain regression runners over their corpus, part of the unit tests.
option(TAU_FUZZ "Build the libFuzzer targets (clang)" OFF)
# Debian's hardening flags (what dpkg-buildflags gives on Debian 12 with hardening=+all; PIE is
# the compilers' default there), on every build the package can come from: the dev preset's
# build is then the package's code plus line tables (tools/package --from build/dev). Off
# under the sanitizers, whose runtimes replace the checked functions.
option(TAU_HARDENING "Debian's hardening flags (fortify, stack protector, relro, bind-now)" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)

# ---- dependencies (all from Debian 12 packages, see tools/deps) ---------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(tomlplusplus REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(CycloneDDS REQUIRED)

if(TAU_HARDENING AND NOT TAU_SANITIZER AND NOT TAU_FUZZ)
  # _FORTIFY_SOURCE needs the optimiser: not in a Debug build.
  add_compile_options(-fstack-protector-strong -Wformat -Werror=format-security -Wdate-time
                      $<$<NOT:$<CONFIG:Debug>>:-D_FORTIFY_SOURCE=2>)
  add_link_options(LINKER:-z,relro LINKER:-z,now)
endif()

# Warnings and sanitizers on our own targets only.
function(tau_target_options target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion
                                           $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor>)
  if(TAU_SANITIZER)
    target_compile_options(${target} PRIVATE -fsanitize=${TAU_SANITIZER} -fno-omit-frame-pointer
                                             -fno-sanitize-recover=all)
    target_link_options(${target} PRIVATE -fsanitize=${TAU_SANITIZER})
  endif()
  if(TAU_FUZZ)
    # Coverage feedback for libFuzzer in everything the fuzz targets reach.
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
  if(TAU_CLANG_TIDY)
    set_target_properties(${target} PROPERTIES CXX_CLANG_TIDY clang-tidy)
  endif()
endfunction()

# The reference geometry ships with the project and is the default everywhere.
set(TAU_DATA_DIR_BUILD "${CMAKE_CURRENT_SOURCE_DIR}/controller/data")
set(TAU_DATA_DIR_INSTALL "${CMAKE_INSTALL_FULL_DATADIR}/tau")

add_subdirectory(idl)
add_subdirectory(controller)
add_subdirectory(drivers)
add_subdirectory(tools)

if(TAU_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
elseif(TAU_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# ---- deployment files -----------------------------------------------------------------------
# The units run /usr/bin/tau-controller and read /etc/tau: install with the prefix /usr (the
# package does, tools/package; then CMAKE_INSTALL_FULL_SYSCONFDIR is /etc).
set(TAU_DOC_DIR ${CMAKE_INSTALL_DATAROOTDIR}/doc/tau-controller)
install(FILES systemd/tau-controller.service systemd/tau-fake-drive@.service
        DESTINATION lib/systemd/system)
install(FILES systemd/tau-controller.sysusers DESTINATION lib/sysusers.d RENAME tau-controller.conf)
install(FILES systemd/controller.toml systemd/cyclonedds.xml
        DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/tau)
install(FILES systemd/80-can0.network systemd/80-can0.link
              systemd/tau-controller.service.d/10-cpu-isolation.conf.example
              systemd/tau-controller.service.d/20-dds-subnet.conf.example
        DESTINATION ${TAU_DOC_DIR}/examples)
# DDS Security: the templates tau-dds-certs fills in and signs (it looks in ../share/tau beside
# itself), and the secure Cyclone configuration as an example.
install(FILES systemd/dds-security/governance.xml
              systemd/dds-security/permissions-controller.xml.in
              systemd/dds-security/permissions-cell.xml.in
              systemd/dds-security/permissions-monitor.xml.in
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tau/dds-security)
install(FILES systemd/dds-security/cyclonedds-secure.xml DESTINATION ${TAU_DOC_DIR}/examples)
install(PROGRAMS tools/dds-certs DESTINATION ${CMAKE_INSTALL_BINDIR} RENAME tau-dds-certs)
install(FILES README.md DESTINATION ${TAU_DOC_DIR})
include(cmake/packaging.cmake)
