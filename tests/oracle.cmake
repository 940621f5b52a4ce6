qc_add_test(test_oracle LABELS cpu SOURCES oracle_test.cpp)
