# What only the OpenCL backend has (label `opencl`), built when the backend
# is: test_opencl (opencl_test.cpp): a prepared backend, kernel build
# failures, no platform, start-up, chunked inputs under a forced small
# largest allocation, and its dedupe forms (PoCL's basic device, the table's
# probing and epochs). Its conformance to the reference is test_conformance
# (tests/conformance.cmake), its pipeline tests test_pipeline
# (tests/pipeline.cmake), both with label `opencl` on its cases.
# PoCL's kernel cache and quadcell's program-binary cache live in the build
# tree (QC_TEST_CACHES, tests/CMakeLists.txt).
# Not run under the sanitizers: PoCL's JIT in an ASan process is out of scope.
get_property(qc_have_opencl GLOBAL PROPERTY QUADCELL_HAVE_OPENCL)
if(qc_have_opencl AND NOT QUADCELL_SANITIZE)
  qc_add_test(test_opencl LABELS opencl ONE_PROCESS SOURCES opencl_test.cpp)
endif()
