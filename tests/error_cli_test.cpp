// measure / render / compare / simplify --measure through the tool.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_support.h"

namespace fs = std::filesystem;

namespace qc {
namespace {

std::string q(const std::string& s) { return "\"" + s + "\""; }

// Width and height from a PNG's IHDR.
bool png_size(const std::string& path, uint32_t* w, uint32_t* h) {
  std::ifstream f(path, std::ios::binary);
  unsigned char b[24];
  if (!f.read(reinterpret_cast<char*>(b), 24)) return false;
  if (b[0] != 0x89 || b[1] != 'P' || b[2] != 'N' || b[3] != 'G') return false;
  *w = uint32_t(b[16]) << 24 | uint32_t(b[17]) << 16 | uint32_t(b[18]) << 8 | b[19];
  *h = uint32_t(b[20]) << 24 | uint32_t(b[21]) << 16 | uint32_t(b[22]) << 8 | b[23];
  return true;
}

class ErrorCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = test::temp_dir();
    cow = test::repo_data("cgal_cow.off");
    lod = dir + "/cow-lod.ply";
    std::string log;
    ASSERT_EQ(
        test::run_tool("simplify " + q(cow) + " " + q(lod) + " --target-triangles 600 -q", &log), 0)
        << log;
  }
  std::string dir, cow, lod;
};

TEST_F(ErrorCli, MeasureReportsJsonAndColours) {
  const std::string js = dir + "/m.json", colours = dir + "/colours.ply";
  std::string log;
  ASSERT_EQ(test::run_tool("measure " + q(cow) + " " + q(lod) + " --samples 4 --json " + q(js) +
                               " --error-colors " + q(colours),
                           &log),
            0)
      << log;
  for (const char* s : {"A -> B", "B -> A", "both", "% diag", "samples/s"})
    EXPECT_NE(log.find(s), std::string::npos) << s << "\n" << log;
  std::ifstream f(js);
  const auto j = nlohmann::json::parse(f);
  EXPECT_EQ(j["a"]["file"], cow);
  EXPECT_EQ(j["a_to_b"]["samples"]["faces"].get<uint64_t>() +
                j["a_to_b"]["samples"]["edges"].get<uint64_t>(),
            4u * 5804u);
  const double h = j["hausdorff_relative"];
  EXPECT_GT(h, 0.0);
  EXPECT_LT(h, 0.1);
  EXPECT_DOUBLE_EQ(h, j["combined"]["relative"]["max"].get<double>());
  EXPECT_GE(j["combined"]["max"].get<double>(), j["combined"]["p99"].get<double>());
  const Mesh c = test::load(colours);
  EXPECT_EQ(c.triangle_count(), 5804u);
  EXPECT_TRUE(c.has_colors());
}

TEST_F(ErrorCli, RenderAndCompareWritePngs) {
  const std::string r = dir + "/r.png", c = dir + "/c.png";
  std::string log;
  ASSERT_EQ(
      test::run_tool("render " + q(lod) + " -o " + q(r) + " --size 160x120 --view side --wireframe",
                     &log),
      0)
      << log;
  uint32_t w = 0, h = 0;
  ASSERT_TRUE(png_size(r, &w, &h));
  EXPECT_EQ(w, 160u);
  EXPECT_EQ(h, 120u);
  ASSERT_EQ(test::run_tool("render " + q(lod) + " -o " + q(r) +
                               " --size 64x64 --shading smooth --camera 0,0,5,0,0,0",
                           &log),
            0)
      << log;
  ASSERT_EQ(test::run_tool("compare " + q(cow) + " " + q(lod) + " -o " + q(c) +
                               " --size 200x150 --samples 2 -q",
                           &log),
            0)
      << log;
  ASSERT_TRUE(png_size(c, &w, &h));
  EXPECT_EQ(w, 600u);
  EXPECT_GT(h, 150u);
}

TEST_F(ErrorCli, SimplifyMeasureAddsTheErrorToStats) {
  const std::string out = dir + "/s.ply", stats = dir + "/s.json";
  std::string log;
  ASSERT_EQ(test::run_tool("simplify " + q(cow) + " " + q(out) +
                               " --target-triangles 600 --measure --stats " + q(stats),
                           &log),
            0)
      << log;
  EXPECT_NE(log.find("B -> A"), std::string::npos) << log;
  std::ifstream f(stats);
  const auto j = nlohmann::json::parse(f);
  ASSERT_TRUE(j.contains("error"));
  EXPECT_GT(j["error"]["mean_relative"].get<double>(), 0.0);
  EXPECT_GE(j["error"]["hausdorff_relative"].get<double>(),
            j["error"]["mean_relative"].get<double>());
}

TEST_F(ErrorCli, FailuresAreOneLine) {
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"measure " + q(dir + "/missing.ply") + " " + q(lod), "missing.ply"},
      {"render " + q(lod) + " -o " + q(dir + "/x.png") + " --size 12", "--size"},
      {"render " + q(lod) + " -o " + q(dir + "/x.png") + " --camera 1,2", "--camera"},
      {"render " + q(lod) + " -o " + q(dir + "/no/such/x.png"), "x.png"},
      {"compare " + q(cow) + " " + q(dir + "/missing.off") + " -o " + q(dir + "/x.png"),
       "missing.off"},
  };
  for (const auto& c : cases) {
    std::string log;
    EXPECT_NE(test::run_tool(c.args, &log), 0) << c.args;
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
    EXPECT_NE(log.find(c.expect), std::string::npos) << log;
  }
  EXPECT_FALSE(fs::exists(dir + "/x.png"));
}

}  // namespace
}  // namespace qc
