// Linked into every Vulkan test executable: the validation layer must be on
// (QUADCELL_VK_VALIDATION=1, which test_env.cpp sets unless set) and must have said
// nothing. ctest runs each test in its own process, so a message fails the
// test that caused it.
#include <gtest/gtest.h>

#include <cstdlib>

#include "vulkan/vulkan_backend.h"

namespace {

class ValidationGuard : public ::testing::Environment {
 public:
  void SetUp() override {
    const char* v = std::getenv("QUADCELL_VK_VALIDATION");
    ASSERT_TRUE(v && std::string(v) == "1") << "run the Vulkan tests with QUADCELL_VK_VALIDATION=1 "
                                               "(the test binary sets it unless set)";
  }
  void TearDown() override {
    EXPECT_EQ(qc::vk::validation_messages(), 0u)
        << "the Vulkan validation layer reported messages (see stderr)";
  }
};

[[maybe_unused]] ::testing::Environment* const kGuard =
    ::testing::AddGlobalTestEnvironment(new ValidationGuard);

}  // namespace
