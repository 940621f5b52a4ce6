// Every file the tool writes goes one way (core/output_file.h): whole or not
// at all, checked before the work, never replacing the input, a file it did
// not make, or a node that is not a regular file.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "test_support.h"

namespace fs = std::filesystem;

namespace qc {
namespace {

using test::expect_one_line_error;
using test::run_sh;

using test::folder_snapshot;
using test::quoted_arg;

class OutputFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::temp_dir();
    in_ = dir_ + "/in.ply";
    std::string log;
    ASSERT_EQ(test::run_tool("simplify " + quoted_arg(test::repo_data("cgal_cow.off")) + " " +
                                 quoted_arg(in_) + " -q --grid 24",
                             &log),
              0)
        << log;
  }
  std::string dir_, in_;
};

TEST_F(OutputFiles, TheInputIsNeverReplacedUnlessAsked) {
  const auto before = folder_snapshot(dir_);
  for (const std::string& out :
       {in_, dir_ + "/./in.ply", dir_ + "/../" + fs::path(dir_).filename().string() + "/in.ply"}) {
    std::string log;
    const int rc =
        test::run_tool("simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(out), &log);
    expect_one_line_error(rc, log, "is the input file");
    EXPECT_EQ(folder_snapshot(dir_), before);
  }
  // A hard link is the same file, however spelled.
  ASSERT_EQ(::link(in_.c_str(), (dir_ + "/link.ply").c_str()), 0);
  std::string log;
  expect_one_line_error(
      test::run_tool(
          "simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(dir_ + "/link.ply"), &log),
      log, "is the input file");
  // --overwrite-input replaces it.
  ASSERT_EQ(test::run_tool(
                "simplify -q --grid 8 --overwrite-input " + quoted_arg(in_) + " " + quoted_arg(in_),
                &log),
            0)
      << log;
  EXPECT_LT(test::load(in_).triangle_count(), test::load(dir_ + "/link.ply").triangle_count());
}

TEST_F(OutputFiles, AFailedStatsWriteLeavesAnEarlierOutputAsItWas) {
  const std::string out = dir_ + "/out.ply";
  std::string log;
  ASSERT_EQ(
      test::run_tool("simplify -q --grid 16 " + quoted_arg(in_) + " " + quoted_arg(out), &log), 0)
      << log;
  const auto before = folder_snapshot(dir_);
  const int rc =
      test::run_tool("simplify -q --grid 8 --stats " + quoted_arg(dir_ + "/no/such/s.json") + " " +
                         quoted_arg(in_) + " " + quoted_arg(out),
                     &log);
  expect_one_line_error(rc, log, "s.json");
  EXPECT_EQ(folder_snapshot(dir_), before);
}

TEST_F(OutputFiles, UnwritableOutputsAreFoundBeforeTheWork) {
  fs::create_directory(dir_ + "/sub");
  const auto before = folder_snapshot(dir_);
  struct Case {
    std::string args, expect;
  } cases[] = {
      {"simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(dir_ + "/sub"),
       "is a directory"},
      {"simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(dir_ + "/x.unknown"),
       "cannot write this extension"},
      {"simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(dir_ + "/none/x.ply"),
       "does not exist"},
      {"simplify -q --lods 2 " + quoted_arg(in_) + " " + quoted_arg(dir_ + "/none/x.ply"),
       "does not exist"},
      {"simplify -q --lods 2 " + quoted_arg(in_) + " " + quoted_arg(dir_ + "/x.unknown"),
       "cannot write this extension"},
      {"compare " + quoted_arg(in_) + " " + quoted_arg(in_) + " -o " +
           quoted_arg(dir_ + "/none/c.png"),
       "does not exist"},
      {"measure " + quoted_arg(in_) + " " + quoted_arg(in_) + " --json " +
           quoted_arg(dir_ + "/none/m.json"),
       "does not exist"},
      {"measure " + quoted_arg(in_) + " " + quoted_arg(in_) + " --error-colors " + quoted_arg(in_),
       "is an input file"},
  };
  for (const auto& c : cases) {
    std::string log;
    expect_one_line_error(test::run_tool(c.args, &log), log, c.expect);
    EXPECT_EQ(folder_snapshot(dir_), before) << c.args;
  }
}

TEST_F(OutputFiles, ADeviceOrFifoIsWrittenIntoNotReplaced) {
  std::string log;
  // /dev/null stays the character device it is (as root, a rename would
  // have replaced it with a regular file).
  ASSERT_EQ(
      test::run_tool(
          "simplify -q --grid 8 --ascii " + quoted_arg(in_) + " /dev/null --stats /dev/null", &log),
      0)
      << log;
  struct stat st;
  ASSERT_EQ(::stat("/dev/null", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  // A FIFO: the mesh arrives at its reader, the FIFO stays.
  const std::string fifo = dir_ + "/pipe.ply";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string copy = dir_ + "/from_pipe.ply";
  FILE* reader = ::popen(("cat " + quoted_arg(fifo) + " > " + quoted_arg(copy)).c_str(), "r");
  ASSERT_NE(reader, nullptr);
  ASSERT_EQ(
      test::run_tool("simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(fifo), &log), 0)
      << log;
  ::pclose(reader);
  ASSERT_EQ(::stat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));
  EXPECT_GT(test::load(copy).triangle_count(), 10u);
}

TEST_F(OutputFiles, APlantedSymlinkAtTheOldTemporaryNameIsNotFollowed) {
  // The old temporary name was OUT.tmp-PID; a link planted at any such name
  // must not receive the write.
  const std::string victim = dir_ + "/victim.txt";
  { std::ofstream(victim) << "keep me\n"; }
  const std::string out = dir_ + "/out.ply";
  for (int pid = 1; pid < 64; ++pid)
    fs::create_symlink(victim, out + ".tmp-" + std::to_string(pid));
  std::string log;
  ASSERT_EQ(test::run_tool("simplify -q --grid 8 " + quoted_arg(in_) + " " + quoted_arg(out) +
                               " --stats " + quoted_arg(dir_ + "/s.json"),
                           &log),
            0)
      << log;
  EXPECT_EQ(test::slurp(victim), "keep me\n");
  EXPECT_TRUE(fs::is_regular_file(out) && !fs::is_symlink(out));
}

TEST_F(OutputFiles, ModeFollowsTheUmaskOrTheReplacedFile) {
  const std::string out = dir_ + "/out.ply";
  std::string log;
  ASSERT_EQ(run_sh("umask 027; exec \"$0\" simplify -q --grid 8 " + in_ + " " + out, &log), 0)
      << log;
  struct stat st;
  ASSERT_EQ(::stat(out.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
  ASSERT_EQ(::chmod(out.c_str(), 0604), 0);
  ASSERT_EQ(
      test::run_tool("simplify -q --grid 12 " + quoted_arg(in_) + " " + quoted_arg(out), &log), 0)
      << log;
  ASSERT_EQ(::stat(out.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0604u);
}

TEST_F(OutputFiles, ASignalDuringTheWriteLeavesNoTemporary) {
  // A large ascii output, killed once its temporary exists (the write has
  // begun): afterwards the folder holds what it held before, and nothing else.
  const std::string big = dir_ + "/big.ply";
  std::string log;
  ASSERT_EQ(test::run_tool("generate " + quoted_arg(big) + " -n 2000000", &log), 0) << log;
  const auto before = folder_snapshot(dir_);
  const std::string tmp_glob = dir_ + "/out.ply.tmp-*";
  for (const char* sig : {"INT", "TERM"}) {
    run_sh("\"$0\" simplify -q --grid 2000 --ascii " + big + " " + dir_ + "/out.ply & p=$!; " +
               "while kill -0 $p 2>/dev/null && ! ls " + tmp_glob +
               " >/dev/null 2>&1; do sleep 0.005; done; " + "ls " + tmp_glob +
               " >/dev/null 2>&1 && echo writing; kill -" + sig + " $p; wait $p; echo status=$?",
           &log);
    EXPECT_NE(log.find("writing"), std::string::npos)
        << sig << ": the run ended before its write began\n"
        << log;
    EXPECT_NE(log.find(std::string("status=") + (sig[0] == 'I' ? "130" : "143")), std::string::npos)
        << log;
    EXPECT_EQ(folder_snapshot(dir_), before) << sig;
  }
}

}  // namespace
}  // namespace qc
