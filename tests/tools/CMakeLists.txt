# Tests of the tools' shared code: the command-line parser (tools/cli) and the IDL names; and
# tau-cell's parts without DDS traffic (tools/tau-cell, library tau_cell_core).
tau_add_unit_test(cli_test SOURCES args_test.cpp LIBS tau::cli)
if(TARGET tau_cell_core)
  tau_add_unit_test(tau_cell_test SOURCES tau_cell_test.cpp LIBS tau_cell_core)
  tau_add_unit_test(tau_cell_progress_test SOURCES progress_test.cpp LIBS tau_cell_core)
endif()

# tools/cell/campaign_check.py (the fault campaign's invariants) on synthetic runs.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME campaign_check_test
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/campaign_check_test.py)
set_tests_properties(campaign_check_test PROPERTIES LABELS unit TIMEOUT 120)
