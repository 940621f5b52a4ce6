// The tool at the limits of the machine: too little memory (ulimit -v in a
// child shell), a full disk (a small tmpfs where one can be mounted, and the
// file-size limit, ulimit -f, everywhere), and values past what a size can
// hold. Each run must end in one "quadcell: error:" line with a non-zero
// exit and leave the folder as it was: never an abort, a crash, or a part
// of a file. Release build only (tests/CMakeLists.txt): AddressSanitizer
// cannot start under a lowered ulimit -v.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "test_support.h"

namespace fs = std::filesystem;

namespace qc {
namespace {

using test::expect_one_line_error;
using test::folder_snapshot;
using test::quoted_arg;

class ResourceLimits : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(test::temp_dir());
    big_ = new std::string(*dir_ + "/big.ply");
    std::string log;
    ASSERT_EQ(test::run_tool("generate -n 1000000 " + quoted_arg(*big_), &log), 0) << log;
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete big_;
  }
  static std::string* dir_;
  static std::string* big_;  // 1M triangles, 19 MB
};
std::string* ResourceLimits::dir_ = nullptr;
std::string* ResourceLimits::big_ = nullptr;

// Under each address-space limit a run either succeeds or fails in the one
// form, naming the input, the stage, and the allocation that failed; the
// lowest limits must fail (the case is exercised, not skipped by luck).
TEST_F(ResourceLimits, OutOfMemoryIsOneLineAndLeavesNoOutput) {
  const std::string out_dir = *dir_ + "/oom";
  fs::create_directory(out_dir);
  const std::string out = out_dir + "/out.ply";
  struct Mode {
    const char* name;
    std::string args;
  } modes[] = {
      {"in-core", "--ratio 0.1"},
      {"streamed", "--ratio 0.1 --stream"},
      {"octree", "--ratio 0.1 --octree"},
      {"probabilistic octree", "--ratio 0.1 --octree=probabilistic"},
      {"levels of detail", "--lods 4"},
  };
  for (const Mode& m : modes) {
    int failed = 0;
    for (int mib : {50, 70, 90, 120, 160, 220}) {
      const auto before = folder_snapshot(out_dir);
      std::string log;
      const int rc =
          test::run_sh("ulimit -v " + std::to_string(mib * 1024) + "; exec \"$0\" simplify -q " +
                           m.args + " " + *big_ + " " + out,
                       &log);
      SCOPED_TRACE(std::string(m.name) + " under " + std::to_string(mib) + " MiB");
      // Below what the dynamic loader needs to map the libraries, the tool
      // never starts: nothing of quadcell's to check.
      if (rc == 127 && log.find("error while loading shared libraries") != std::string::npos)
        continue;
      if (rc == 0) {
        EXPECT_EQ(log, "");
        for (const auto& e : fs::directory_iterator(out_dir)) fs::remove(e.path());
        continue;
      }
      ++failed;
      expect_one_line_error(rc, log, big_->substr(big_->rfind('/') + 1) + ": out of memory while ");
      EXPECT_EQ(rc, 1);
      EXPECT_NE(log.find(" MiB)"), std::string::npos) << log;  // "(needed N MiB)"
      EXPECT_EQ(folder_snapshot(out_dir), before);
    }
    EXPECT_GT(failed, 0) << m.name << ": no limit was low enough to fail";
  }
}

// The Embree commands under the same limits: a success, or one error line
// and exit 1 (Embree's own out-of-memory report, or ours), never a signal.
TEST_F(ResourceLimits, MeasureRenderAndCompareFailCleanlyWithoutMemory) {
  const std::string out_dir = *dir_ + "/embree";
  fs::create_directory(out_dir);
  const std::string& in = *big_;
  for (const std::string& args :
       {"measure " + in + " " + in, "render " + in + " -o " + out_dir + "/r.png",
        "compare " + in + " " + in + " -o " + out_dir + "/c.png"}) {
    int failed = 0;
    for (int mib : {90, 120, 200, 300}) {
      const auto before = folder_snapshot(out_dir);
      std::string log;
      const int rc = test::run_sh(
          "ulimit -v " + std::to_string(mib * 1024) + "; exec \"$0\" " + args + " >/dev/null",
          &log);
      SCOPED_TRACE(args + " under " + std::to_string(mib) + " MiB");
      if (rc == 127 && log.find("error while loading shared libraries") != std::string::npos)
        continue;
      if (rc == 0) {
        for (const auto& e : fs::directory_iterator(out_dir)) fs::remove(e.path());
        continue;
      }
      ++failed;
      expect_one_line_error(rc, log, "quadcell: error: ");
      EXPECT_EQ(rc, 1);
      EXPECT_EQ(folder_snapshot(out_dir), before);
    }
    EXPECT_GT(failed, 0) << args << ": no limit was low enough to fail";
  }
}

TEST_F(ResourceLimits, AnOctreeCapacityPastTheMemoryIsRefusedBeforeTheWork) {
  for (const char* capacity : {"2147483648", "1073741824"}) {
    std::string log;
    // 1 GiB of address space: the table alone would need 96 or 192 GiB.
    const int rc = test::run_sh(std::string("ulimit -v 1048576; exec \"$0\" simplify -q "
                                            "--octree=probabilistic --octree-capacity ") +
                                    capacity + " " + *big_ + " " + *dir_ + "/cap.ply",
                                &log);
    expect_one_line_error(rc, log, std::string("octree capacity ") + capacity + " needs ");
    EXPECT_FALSE(fs::exists(*dir_ + "/cap.ply"));
  }
  std::string log;
  expect_one_line_error(
      test::run_tool("simplify -q --octree=probabilistic --octree-capacity 4294967296 " +
                         quoted_arg(*big_) + " " + quoted_arg(*dir_ + "/cap.ply"),
                     &log),
      log, "up to 2^31 slots");
}

// Every writer meets a write that fails part-way (the file-size limit: the
// kernel refuses the write past it with EFBIG): the error names the file and
// the folder keeps what it had, an older output included.
TEST_F(ResourceLimits, AWriteThatFailsPartWayLeavesTheOlderFiles) {
  const std::string d = *dir_ + "/fsize";
  fs::create_directory(d);
  const std::string in = d + "/in.ply";
  std::string log;
  ASSERT_EQ(
      test::run_tool("simplify -q --grid 60 " + quoted_arg(*big_) + " " + quoted_arg(in), &log), 0)
      << log;
  ASSERT_EQ(test::run_tool(
                "simplify -q --grid 8 " + quoted_arg(in) + " " + quoted_arg(d + "/out.ply"), &log),
            0)
      << log;
  const std::string sz = " --size 1600x1200";
  struct Case {
    std::string args, file;
  } cases[] = {
      {"simplify -q --grid 50 IN " + d + "/out.ply", "out.ply"},
      {"simplify -q --grid 50 --ascii IN " + d + "/out.ply", "out.ply"},
      {"simplify -q --grid 50 IN " + d + "/out.obj", "out.obj"},
      {"simplify -q --grid 50 IN " + d + "/out.stl", "out.stl"},
      {"simplify -q --lods 3 IN " + d + "/lods.ply", "lods.lod0.ply"},
      {"simplify -q --lods 3 IN " + d + "/lods.glb", "lods.glb"},
      {"simplify -q --lods 3 IN " + d + "/lods.gltf", "lods.gltf"},
      {"render IN -o " + d + "/r.png" + sz, "r.png"},
      {"compare IN IN -o " + d + "/c.png" + sz + " --json " + d + "/c.json", "c.png"},
  };
  const auto before = folder_snapshot(d);
  for (const Case& c : cases) {
    std::string args = c.args;
    for (size_t at; (at = args.find("IN")) != std::string::npos;) args.replace(at, 2, in);
    // 32 blocks of 512 bytes: 16 KiB per file.
    const int rc = test::run_sh("ulimit -f 32; exec \"$0\" " + args, &log);
    SCOPED_TRACE(args);
    expect_one_line_error(rc, log, c.file + ": write failed: File too large");
    EXPECT_EQ(folder_snapshot(d), before);
  }
}

// A real full disk, where this machine lets the test mount a small tmpfs
// (root; not in every container): a chain of levels is written all or
// nothing, so the level that does not fit takes the ones before it along.
TEST_F(ResourceLimits, AFullDiskLeavesNoPartOfTheChain) {
  const std::string d = *dir_ + "/tmpfs";
  fs::create_directory(d);
  if (::mount("tmpfs", d.c_str(), "tmpfs", 0, "size=96k") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno)
                 << "); the file-size limit test covers the writers";
  struct Unmount {
    std::string path;
    ~Unmount() { ::umount(path.c_str()); }
  } unmount{d};
  const std::string in = *dir_ + "/chain_in.ply";
  std::string log;
  ASSERT_EQ(
      test::run_tool("simplify -q --grid 60 " + quoted_arg(*big_) + " " + quoted_arg(in), &log), 0)
      << log;
  test::spit(d + "/keep.txt", "an older file\n");
  const auto before = folder_snapshot(d);
  // The finest level fits in 96 KiB; the whole chain does not.
  for (const char* out : {"/l.ply", "/l.obj", "/l.glb"}) {
    const int rc =
        test::run_tool("simplify -q --lods 4 " + quoted_arg(in) + " " + quoted_arg(d + out), &log);
    SCOPED_TRACE(out);
    expect_one_line_error(rc, log, "No space left on device");
    EXPECT_EQ(folder_snapshot(d), before);
  }
}

TEST(HostileValues, SizesPastTheirTypeAreRefusedNotWrapped) {
  const std::string d = test::temp_dir();
  const std::string mesh = test::repo_data("cgal_cow.off");
  const auto before = folder_snapshot(d);
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"render " + quoted_arg(mesh) + " -o " + d + "/r.png --size 4294967297x1",
       "--size must be WxH"},
      {"render " + quoted_arg(mesh) + " -o " + d + "/r.png --size 1x18446744073709551617",
       "--size must be WxH"},
      {"render " + quoted_arg(mesh) + " -o " + d + "/r.png --size -1x100", "--size must be WxH"},
      {"simplify -q --grid 4294967297 " + quoted_arg(mesh) + " " + d + "/o.ply", "--grid"},
      {"simplify -q --target-triangles 99999999999999999999999 " + quoted_arg(mesh) + " " + d +
           "/o.ply",
       "--target-triangles"},
  };
  for (const Case& c : cases) {
    std::string log;
    SCOPED_TRACE(c.args);
    expect_one_line_error(test::run_tool(c.args, &log), log, c.expect);
    EXPECT_EQ(folder_snapshot(d), before);
  }
}

// The stages compute in single precision on the unit cube: an extent whose
// scale would leave the normal floats is refused, one that does not is
// simplified within its box.
TEST(HostileValues, AMeshWiderThanFloatsResolveIsAnErrorNotAWrongResult) {
  const std::string d = test::temp_dir();
  auto tetra = [&](const std::string& name, double s) {
    char text[512];
    std::snprintf(text, sizeof text,
                  "OFF\n4 4 0\n%.9g 0 0\n%.9g 0 0\n0 %.9g 0\n0 0 %.9g\n"
                  "3 0 1 2\n3 0 2 3\n3 0 3 1\n3 1 3 2\n",
                  -s, s, s, s);
    test::spit(d + "/" + name, text);
    return d + "/" + name;
  };
  for (double s : {3e38, 1e36, 1e-32}) {
    const std::string in = tetra("wide.off", s);
    std::string log;
    SCOPED_TRACE(s);
    expect_one_line_error(
        test::run_tool("simplify -q --grid 4 " + quoted_arg(in) + " " + quoted_arg(d + "/out.ply"),
                       &log),
        log, "wide.off: the mesh spans ");
    EXPECT_FALSE(fs::exists(d + "/out.ply"));
  }
  const std::string in = tetra("big.off", 1e29);
  std::string log;
  ASSERT_EQ(test::run_tool(
                "simplify -q --grid 8 " + quoted_arg(in) + " " + quoted_arg(d + "/out.ply"), &log),
            0)
      << log;
  const Mesh out = test::load(d + "/out.ply");
  ASSERT_GT(out.vertex_count(), 0u);
  for (size_t i = 0; i < out.positions.size(); ++i) {
    EXPECT_TRUE(std::isfinite(out.positions[i]));
    EXPECT_LE(std::fabs(out.positions[i]), 1.0001e29f) << i;
  }
}

TEST(HostileValues, CommandLineErrorsAreOneLine) {
  const std::string mesh = test::repo_data("cgal_cow.off");
  for (const std::string& args :
       {std::string("simplify --no-such-option a b"), std::string("simplify"),
        std::string("no-such-command"), "simplify --grid 0 " + quoted_arg(mesh) + " /tmp/x.ply",
        "simplify --representative nope " + quoted_arg(mesh) + " /tmp/x.ply"}) {
    std::string log;
    SCOPED_TRACE(args);
    const int rc = test::run_tool(args, &log);
    expect_one_line_error(rc, log, "--help");
    EXPECT_EQ(rc, 1);
  }
  std::string log;
  EXPECT_EQ(test::run_tool("--help", &log), 0);
  EXPECT_NE(log.find("simplify"), std::string::npos);
}

}  // namespace
}  // namespace qc
