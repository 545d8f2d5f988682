# Tests of the tools' shared code: the command-line parser (tools/cli) and the IDL names.
tau_add_unit_test(cli_test SOURCES args_test.cpp LIBS tau::cli)
tau_add_unit_test(dds_names_test SOURCES dds_names_test.cpp LIBS tau::dds)
