# Tests of tau::cli (controller/cli), the command-line parser of tau-controller and the tools.
tau_add_unit_test(cli_test SOURCES args_test.cpp LIBS tau::cli)
