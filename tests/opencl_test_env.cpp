// Linked into the OpenCL test binaries: PoCL's kernel cache and quadcell's
// program-binary cache live in the build tree (QC_TEST_*_CACHE_DIR, set by
// tests/opencl.cmake), so runs are repeatable and do not read or fill
// ~/.cache. Set here, before main and any OpenCL call, rather than through
// ctest's ENVIRONMENT property: gtest_discover_tests (CMake 3.25) writes a
// list-valued property as separate arguments, so only its first variable
// reached the tests. A variable already set is left as it is.
#include <cstdlib>

namespace {
const bool kCachesInBuildTree = [] {
  ::setenv("POCL_CACHE_DIR", QC_TEST_POCL_CACHE_DIR, 0);
  ::setenv("QUADCELL_CL_CACHE_DIR", QC_TEST_QUADCELL_CL_CACHE_DIR, 0);
  return true;
}();
}  // namespace
