#include "env/core/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace cleanarena::core {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cleanarena_atomic_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesCreatesDirectoriesAndReplaces) {
  const fs::path target = dir_ / "a" / "b.json";
  WriteFileAtomically(target.string(), "first");
  EXPECT_EQ(Slurp(target), "first");
  WriteFileAtomically(target.string(), "second, longer");
  EXPECT_EQ(Slurp(target), "second, longer");
  int files = 0;
  for (const auto& e : fs::directory_iterator(target.parent_path())) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1) << "a temporary file was left behind";
}

TEST_F(AtomicFileTest, FailureLeavesTargetUntouched) {
  const fs::path target = dir_ / "keep.txt";
  WriteFileAtomically(target.string(), "kept");
  // renaming a file over a directory fails: the directory stands in for a busy target
  const fs::path blocked = dir_ / "blocked";
  fs::create_directories(blocked / "inside");
  EXPECT_THROW(WriteFileAtomically(blocked.string(), "x"), std::runtime_error);
  EXPECT_TRUE(fs::is_directory(blocked));
  EXPECT_EQ(Slurp(target), "kept");
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 2) << "a temporary file was left behind";
}

}  // namespace
}  // namespace cleanarena::core
