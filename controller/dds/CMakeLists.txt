# OpenSSL (libssl-dev): the security files are verified before the participant is made.
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(tau_dds STATIC
  participant.cpp security.cpp robot_endpoint.cpp names.cpp security_check.cpp)
add_library(tau::dds ALIAS tau_dds)
target_include_directories(tau_dds PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(tau_dds PUBLIC tau::idl CycloneDDS::ddsc PRIVATE OpenSSL::Crypto)
tau_target_options(tau_dds)

# Cyclone DDS's security plugins, named by absolute path (Debian puts them in a directory of
# their own, package libddsc0debian).
set(TAU_DDS_SECURITY_PLUGIN_DIR "/usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/libddsc0debian"
    CACHE PATH "directory of libdds_security_{auth,ac,crypto}.so")
if(NOT EXISTS "${TAU_DDS_SECURITY_PLUGIN_DIR}/libdds_security_auth.so")
  message(WARNING "no libdds_security_auth.so in ${TAU_DDS_SECURITY_PLUGIN_DIR}: [dds] security "
                  "will refuse to start (install libddsc0debian or set TAU_DDS_SECURITY_PLUGIN_DIR)")
endif()
target_compile_definitions(tau_dds PRIVATE
  TAU_DDS_SECURITY_PLUGIN_DIR="${TAU_DDS_SECURITY_PLUGIN_DIR}")
