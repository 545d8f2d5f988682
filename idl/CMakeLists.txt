# DDS types (Cyclone DDS C API): idl/tau.idl -> generated tau.h/tau.c in one target.
idlc_generate(TARGET tau_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/tau.idl DEFAULT_EXTENSIBILITY final)
add_library(tau::idl ALIAS tau_idl)
