qc_add_test(test_quadric LABELS unit SOURCES quadric_test.cpp)
qc_add_test(test_pipeline LABELS cpu SOURCES pipeline_test.cpp)
qc_add_test(test_real_meshes LABELS cpu SOURCES real_mesh_test.cpp)
qc_add_test(test_cli LABELS cpu SOURCES cli_test.cpp)
