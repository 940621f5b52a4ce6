// Linked into every test binary: sets the environment the tests expect
// (QC_TEST_ENV, "NAME=value|NAME=value", from tests/CMakeLists.txt and, for
// the Vulkan binaries with the validation layer on, tests/vulkan.cmake):
// the drivers' and quadcell's caches in the build tree, so runs are
// repeatable and do not read or fill ~/.cache. Set here, before main and any
// driver call, rather than through ctest's ENVIRONMENT property:
// gtest_discover_tests (CMake 3.25) writes a list-valued property as
// separate arguments, so only the first variable reached the tests. A
// variable already set is left as it is.
#include <cstdlib>
#include <string>

namespace {
const bool kTestEnvironmentSet = [] {
  const std::string all = QC_TEST_ENV;
  for (size_t begin = 0; begin < all.size();) {
    size_t end = all.find('|', begin);
    if (end == std::string::npos) end = all.size();
    const std::string entry = all.substr(begin, end - begin);
    const size_t eq = entry.find('=');
    if (eq != std::string::npos && eq > 0)
      ::setenv(entry.substr(0, eq).c_str(), entry.c_str() + eq + 1, 0);
    begin = end + 1;
  }
  return true;
}();
}  // namespace
