tau_add_unit_test(comp_table_test SOURCES table_test.cpp LIBS tau::compensation)
tau_add_unit_test(comp_test SOURCES compensation_test.cpp
                  LIBS tau::compensation tau::calibration tau::kinematics)
tau_add_benchmark(comp_bench SOURCES comp_bench.cpp
                  LIBS tau::compensation tau::calibration tau::kinematics)
