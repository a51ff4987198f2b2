// check_output_file / check_output_folder: what a tool says before the work, and
// that checking leaves nothing behind.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <imucal/output_file.hpp>

#include "temp_files.hpp"

namespace {

namespace fs = std::filesystem;
using imucal::check_output_file;
using imucal::check_output_folder;
using imucal::test::read_file;
using imucal::test::temp_path;

// The folder's entries, to see that a probe file did not stay.
std::size_t entries(const fs::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = temp_path(name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(CheckOutputFile, NewFileInAnExistingFolderIsFineAndLeavesNothing) {
  const fs::path d = fresh_dir("out_ok");
  EXPECT_TRUE(check_output_file(d / "cal.json"));
  EXPECT_EQ(entries(d), 0u);
}

TEST(CheckOutputFile, ExistingFileIsKeptAsItIs) {
  const fs::path d = fresh_dir("out_existing");
  std::ofstream(d / "cal.json") << "precious\n";
  EXPECT_TRUE(check_output_file(d / "cal.json"));
  EXPECT_EQ(read_file(d / "cal.json"), "precious\n");
  EXPECT_EQ(entries(d), 1u);
}

TEST(CheckOutputFile, MissingFolderIsNamed) {
  const fs::path d = fresh_dir("out_missing");
  const auto r = check_output_file(d / "nope" / "cal.json");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, imucal::Errc::io_error);
  EXPECT_EQ(r.error().what(), (d / "nope/cal.json").string() + ": the folder " + (d / "nope").string() +
                                  " does not exist");
}

TEST(CheckOutputFile, AFileInPlaceOfTheFolderIsNamed) {
  const fs::path d = fresh_dir("out_file_as_folder");
  std::ofstream(d / "run.csv") << "t\n";
  const auto r = check_output_file(d / "run.csv" / "cal.json");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, (d / "run.csv").string() + " is a file, not a folder");
}

TEST(CheckOutputFile, AFolderIsNotAFileName) {
  const fs::path d = fresh_dir("out_folder");
  const auto r = check_output_file(d);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "is a folder (give a file name in it)");
}

TEST(CheckOutputFile, AFolderThatTakesNoFileIsRefusedForRootToo) {
  // /proc takes no new file whoever asks (access(2) would say yes to root); the reason
  // is the kernel's (ENOENT for root, EACCES for others), so only the start is fixed.
  const auto r = check_output_file("/proc/cal.json");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().file, "/proc/cal.json");
  EXPECT_TRUE(r.error().message.starts_with("cannot create files in the folder /proc: ")) << r.error().message;
}

TEST(CheckOutputFile, DevicesAreTakenAsTheyAre) {
  EXPECT_TRUE(check_output_file("/dev/null"));
}

TEST(CheckOutputFolder, OneMissingLevelIsCreatedLaterSoItIsFine) {
  const fs::path d = fresh_dir("outdir_ok");
  EXPECT_TRUE(check_output_folder(d / "report"));
  EXPECT_TRUE(check_output_folder(d / "report/"));
  EXPECT_TRUE(check_output_folder(d));
  EXPECT_EQ(entries(d), 0u);
}

TEST(CheckOutputFolder, TwoMissingLevelsNameTheMissingParent) {
  const fs::path d = fresh_dir("outdir_missing");
  const auto r = check_output_folder(d / "typo" / "report");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what(), (d / "typo/report").string() + ": the folder " + (d / "typo").string() +
                                  " does not exist");
}

TEST(CheckOutputFolder, AnExistingFileIsNotAFolder) {
  const fs::path d = fresh_dir("outdir_file");
  std::ofstream(d / "report") << "x\n";
  const auto r = check_output_folder(d / "report");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().message, "exists and is not a folder");
}

TEST(WriteTextFile, AFullDiskSaysWhy) {
  const auto r = imucal::write_text_file("/dev/full", "x");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().what(), "/dev/full: cannot write: No space left on device");
}

}  // namespace
