qc_add_test(test_quadric LABELS unit SOURCES quadric_test.cpp)
qc_add_test(test_parallel LABELS unit SOURCES parallel_test.cpp)
qc_add_test(test_pipeline LABELS cpu SOURCES pipeline_test.cpp)
# Its cases again in one process, as the device suites' are (the reference
# keeps workers and scratch between calls too).
add_test(NAME test_pipeline.one_process COMMAND test_pipeline)
if(QUADCELL_SANITIZE)
  set_tests_properties(test_pipeline.one_process PROPERTIES LABELS asan)
else()
  set_tests_properties(test_pipeline.one_process PROPERTIES LABELS cpu)
endif()
qc_add_test(test_real_meshes LABELS cpu SOURCES real_mesh_test.cpp)
qc_add_test(test_cli LABELS cpu SOURCES cli_test.cpp)
qc_add_test(test_octree LABELS cpu SOURCES octree_test.cpp)
