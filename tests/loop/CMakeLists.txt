tau_add_unit_test(loop_test SOURCES cyclic_test.cpp LIBS tau::loop)
