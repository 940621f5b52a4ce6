# The synthetic mesh generator and mesh_info (topology facts).
qc_add_test(test_gen_info LABELS unit SOURCES gen_info_test.cpp)
