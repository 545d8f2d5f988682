tau_add_unit_test(comp_table_test SOURCES table_test.cpp LIBS tau::comp THREADS)
tau_add_unit_test(comp_test SOURCES compensation_test.cpp
                  LIBS tau::comp tau::calib tau::kin)
tau_add_benchmark(comp_bench SOURCES comp_bench.cpp
                  LIBS tau::comp tau::calib tau::kin)
