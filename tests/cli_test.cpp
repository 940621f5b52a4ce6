// The tool end to end: outputs, stats, and the one-line failures.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_support.h"

namespace fs = std::filesystem;

namespace qc {
namespace {

TEST(Cli, SimplifyWritesTheMeshAndStats) {
  const std::string dir = test::temp_dir();
  const std::string out = dir + "/cow.ply", stats = dir + "/cow.json";
  std::string log;
  const int rc = test::run_tool("simplify \"" + test::repo_data("cgal_cow.off") + "\" \"" + out +
                                    "\" --target-triangles 1000 --stats \"" + stats + "\"",
                                &log);
  ASSERT_EQ(rc, 0) << log;
  Mesh m = test::load(out);
  EXPECT_NEAR(double(m.triangle_count()), 1000.0, 50.0);
  std::ifstream f(stats);
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["input"]["triangles"], 5804);
  EXPECT_EQ(j["output"]["triangles"], m.triangle_count());
  EXPECT_TRUE(j["seconds"]["stages"].contains("accumulate_quadrics"));
  EXPECT_TRUE(j["dropped"].contains("duplicate"));
  EXPECT_NE(log.find("5,804 triangles"), std::string::npos) << log;
}

TEST(Cli, EveryOutputFormatAndRepresentative) {
  const std::string dir = test::temp_dir();
  for (const char* ext : {".ply", ".obj", ".stl"})
    for (const char* rep : {"quadric", "mean", "vertex"}) {
      const std::string out = dir + "/fandisk-" + rep + ext;
      std::string log;
      ASSERT_EQ(test::run_tool("simplify \"" + test::repo_data("cgal_fandisk.off") + "\" \"" + out +
                                   "\" --grid 32 -q --representative " + rep,
                               &log),
                0)
          << log;
      EXPECT_GT(test::load(out).triangle_count(), 100u);
    }
}

TEST(Cli, InputProblemsAreOneLineAndLeaveNoOutput) {
  const std::string dir = test::temp_dir();
  const std::string out = dir + "/never.ply";
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"simplify \"" + dir + "/missing.off\" \"" + out + "\" --grid 8", "missing.off"},
      {"simplify \"" + test::repo_data("cgal_cow.off") + "\" \"" + dir +
           "/no/such/dir/x.ply\" --grid 8",
       "x.ply"},
      {"simplify \"" + test::repo_data("cgal_cow.off") + "\" \"" + dir + "/x.unknown\" --grid 8",
       "x.unknown"},
  };
  for (const auto& c : cases) {
    std::string log;
    EXPECT_NE(test::run_tool(c.args, &log), 0) << c.args;
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
    EXPECT_NE(log.find(c.expect), std::string::npos) << log;
  }
  EXPECT_TRUE(fs::is_empty(dir)) << "a failed run left files behind";
}

TEST(Cli, EmptyMeshIsRejected) {
  const std::string dir = test::temp_dir();
  const std::string in = dir + "/empty.off";
  std::ofstream(in) << "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n";
  std::string log;
  EXPECT_NE(test::run_tool("simplify \"" + in + "\" \"" + dir + "/o.ply\" --grid 4", &log), 0);
  EXPECT_NE(log.find("no triangles"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(dir + "/o.ply"));
}

TEST(Cli, UnreachableTargetWarns) {
  const std::string dir = test::temp_dir();
  std::string log;
  ASSERT_EQ(test::run_tool("simplify \"" + test::repo_data("assimp_cube_binary.ply") + "\" \"" +
                               dir + "/c.ply\" --target-triangles 5000",
                           &log),
            0);
  EXPECT_NE(log.find("warning"), std::string::npos) << log;
}

TEST(Cli, InfoReportsTopology) {
  std::string log;
  ASSERT_EQ(test::run_tool("info --json \"" + test::repo_data("cgal_cow.off") + "\"", &log), 0)
      << log;
  const auto j = nlohmann::json::parse(log);
  EXPECT_EQ(j["vertices"], 2904);
  EXPECT_EQ(j["triangles"], 5804);
  EXPECT_EQ(j["boundary_edges"], 0);
  EXPECT_EQ(j["components"], 1);
}

}  // namespace
}  // namespace qc
