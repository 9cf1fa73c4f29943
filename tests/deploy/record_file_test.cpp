// The record's writer (deploy/recorder/record_file.hpp) without DDS: rows, NaN padding and growing widths, text
// cut at a character boundary, units and root attributes; and a writer killed between flushes (a forked child
// that SIGKILLs itself) leaves a file that opens, with exactly the flushed rows.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "deploy/recorder/record_file.hpp"

namespace {
using hil::record::ColumnKind;
using hil::record::RecordFile;

std::vector<hil::record::TopicSpec> specs() {
  return {{"plant/truth",
           {{"t_s", ColumnKind::kScalar, "s"},
            {"x", ColumnKind::kVector, "m"},
            {"method", ColumnKind::kText, "", 8},
            {"names", ColumnKind::kTextVector, "", 4}}},
          {"system/fault", {{"duration_s", ColumnKind::kScalar, "s"}}}};
}

std::string temp_path(const char* tag) {
  return (std::filesystem::temp_directory_path() / ("hil_record_file_test_" + std::to_string(::getpid()) + tag)).string();
}

TEST(RecordFile, RowsPaddingTextAndAttributes) {
  const std::string path = temp_path(".h5");
  {
    RecordFile f(path, specs(), {{"commit", "abc123"}, {"scenario", "[scenario]\nname = \"x\"\n"}});
    auto& t = f.topic("plant/truth");
    t.scalar("t_s", 0.0);
    t.vector("x", {1, 2});
    t.text("method", "mhe");
    t.texts("names", {"a", "bb"});
    t.end_row();
    f.flush();  // a first part, then a wider row: the width grows, the earlier rows read NaN there
    t.scalar("t_s", 0.1);
    t.vector("x", {3, 4, 5});
    t.text("method", "long\xC3\xA9x");  // 7 bytes with the two of 'é': fits the 8
    t.end_row();
    t.vector("x", {6});  // t_s not set: NaN; x shorter: padded
    t.text("method", "abcdefg\xC3\xA9");  // 'é' would straddle the cut at 8 bytes: dropped
    t.end_row();
    EXPECT_EQ(t.rows(), 3u);
    EXPECT_EQ(t.held(), 2u);
    EXPECT_THROW(f.topic("no/such"), std::out_of_range);
    EXPECT_THROW(t.scalar("x", 1.0), std::logic_error);  // a vector column
  }  // the destructor flushes and closes
  size_t rows = 0, cols = 0;
  auto ts = hil::record::read_column(path, "plant_truth", "t_s", &rows, &cols);
  ASSERT_EQ(rows, 3u);
  EXPECT_EQ(cols, 1u);
  EXPECT_EQ(ts[1], 0.1);
  EXPECT_TRUE(std::isnan(ts[2]));
  auto x = hil::record::read_column(path, "plant_truth", "x", &rows, &cols);  // column-major
  ASSERT_EQ(cols, 3u);
  EXPECT_EQ(x[0 * 3 + 0], 1.0);
  EXPECT_EQ(x[1 * 3 + 0], 2.0);
  EXPECT_TRUE(std::isnan(x[2 * 3 + 0]));  // row 0 was written before the width grew
  EXPECT_EQ(x[2 * 3 + 1], 5.0);
  EXPECT_EQ(x[0 * 3 + 2], 6.0);
  EXPECT_TRUE(std::isnan(x[1 * 3 + 2]));
  auto m = hil::record::read_text_column(path, "plant_truth", "method");
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0], "mhe");
  EXPECT_EQ(m[1], "long\xC3\xA9x");
  EXPECT_EQ(m[2], "abcdefg");
  EXPECT_EQ(hil::record::read_root_attribute(path, "commit"), "abc123");
  EXPECT_EQ(hil::record::read_root_attribute(path, "scenario"), "[scenario]\nname = \"x\"\n");
  EXPECT_NE(hil::record::read_root_attribute(path, "hdf5_version"), "");
  auto d = hil::record::read_column(path, "system_fault", "duration_s", &rows, &cols);
  EXPECT_EQ(rows, 0u);  // a topic without rows is there, empty
  EXPECT_THROW(hil::record::read_column(path, "plant_truth", "nope", &rows, &cols), std::runtime_error);
  EXPECT_THROW(hil::record::read_column(path, "plant_truth", "method", &rows, &cols), std::runtime_error);
  std::filesystem::remove(path);
}

// Memory (docs/recorder.md, "Memory and size"): H5Fstart_swmr_write reopens the datasets with HDF5's default
// 1 MiB chunk cache each, which the recorder's slow columns took many minutes to fill (a climb over a soak);
// the writer sets its own bound again after it.
TEST(RecordFile, ChunkCachesKeepTheirBoundInSwmrMode) {
  const std::string path = temp_path("_cache.h5");
  RecordFile f(path, specs(), {});
  EXPECT_EQ(f.chunk_cache_bytes("plant/truth", "t_s"), 2u * 1024 * 8);    // two 1024-row chunks of doubles
  EXPECT_EQ(f.chunk_cache_bytes("plant/truth", "x"), 16u * 128 * 32 * 8); // a band of 128 x 32 chunks
  EXPECT_EQ(f.chunk_cache_bytes("system/fault", "duration_s"), 2u * 1024 * 8);
  EXPECT_THROW(f.chunk_cache_bytes("plant/truth", "nope"), std::logic_error);
  f.close();
  std::filesystem::remove(path);
}

// --deflate-level: the same rows read back; a level outside 0..9 is refused.
TEST(RecordFile, DeflateKeepsTheRows) {
  const std::string path = temp_path("_deflate.h5");
  EXPECT_THROW(RecordFile(path, specs(), {}, 10), std::invalid_argument);
  {
    RecordFile f(path, specs(), {}, 1);
    auto& t = f.topic("plant/truth");
    for (int k = 0; k < 3000; ++k) {
      t.scalar("t_s", 0.001 * k);
      t.vector("x", {1.0 * k, -2.0 * k});
      t.end_row();
      if (k % 500 == 499) f.flush();
    }
  }
  size_t rows = 0, cols = 0;
  auto ts = hil::record::read_column(path, "plant_truth", "t_s", &rows, &cols);
  ASSERT_EQ(rows, 3000u);
  EXPECT_EQ(ts[2999], 0.001 * 2999);
  auto x = hil::record::read_column(path, "plant_truth", "x", &rows, &cols);
  ASSERT_EQ(cols, 2u);
  EXPECT_EQ(x[1 * 3000 + 1234], -2.0 * 1234);
  std::filesystem::remove(path);
}

TEST(RecordFile, KilledWriterLeavesTheFlushedRows) {
  const std::string path = temp_path("_killed.h5");
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    RecordFile f(path, specs(), {});
    auto& t = f.topic("plant/truth");
    for (int k = 0; k < 5000; ++k) {
      t.scalar("t_s", k);
      t.vector("x", std::vector<double>(4, k));
      t.end_row();
      if (k == 4095) f.flush();  // rows 0..4095 flushed, the rest held when the writer dies
    }
    ::raise(SIGKILL);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
  size_t rows = 0, cols = 0;
  auto ts = hil::record::read_column(path, "plant_truth", "t_s", &rows, &cols);
  ASSERT_EQ(rows, 4096u);
  EXPECT_EQ(ts.front(), 0.0);
  EXPECT_EQ(ts.back(), 4095.0);
  auto x = hil::record::read_column(path, "plant_truth", "x", &rows, &cols);
  ASSERT_EQ(rows, 4096u);
  EXPECT_EQ(x[3 * rows + 4095], 4095.0);
  std::filesystem::remove(path);
}

TEST(RecordFile, UnwritablePathNamesTheFile) {
  const std::string path = temp_path("_no_such_dir") + "/record.h5";  // its directory does not exist
  try {
    RecordFile f(path, specs(), {});
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

}  // namespace
