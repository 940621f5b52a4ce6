qc_add_test(test_quadric LABELS unit SOURCES quadric_test.cpp)
qc_add_test(test_parallel LABELS unit SOURCES parallel_test.cpp)
# Every pipeline test on every backend built (labels cpu, opencl, vulkan;
# asan and the reference only in the sanitizer build), and each backend's
# cases again in one process (the reference keeps workers and scratch
# between calls too). This binary does not ask for PoCL's basic device, so
# its OpenCL cases run on PoCL's default device set (test_conformance and
# test_opencl run on the tool's).
qc_add_backend_test(test_pipeline BACKENDS cpu opencl vulkan SOURCES pipeline_test.cpp)
qc_add_test(test_real_meshes LABELS cpu SOURCES real_mesh_test.cpp)
qc_add_test(test_cli LABELS cpu SOURCES cli_test.cpp)
qc_add_test(test_octree LABELS cpu SOURCES octree_test.cpp)
