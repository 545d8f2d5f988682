# Tests of the tools' shared code: the command-line parser (tools/cli).
tau_add_unit_test(cli_test SOURCES args_test.cpp LIBS tau::cli)
