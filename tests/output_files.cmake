# The tool's output discipline: every file written whole or not at all.
qc_add_test(test_output_files LABELS cpu SOURCES output_files_test.cpp)
