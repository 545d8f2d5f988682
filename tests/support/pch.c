/* The C side of the tests' precompiled header (tests/CMakeLists.txt). */
typedef int tau_test_pch_c;
