// The recorder as a real process: every sample published reaches the MAT file, faults requested on its
// stdin go out on system/fault, and a stop writes the file.
#include <gtest/gtest.h>

#include <filesystem>

#include "deploy/recorder/record_table.hpp"
#include "idl/dds.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;

TEST(Recorder, RecordsEveryTruthSampleAndBridgesFaults) {
  const int domain = hil::test::unique_domain_id();
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  const std::string mat = "/tmp/hil_recorder_test_" + std::to_string(::getpid()) + ".mat";
  std::filesystem::remove(mat);
  hil::test::ChildProcess rec({hil::test::bin_dir() + "/hil-recorder", "--out", mat, "--progress-period-s", "0"},
                              {{"HIL_DOMAIN_ID", std::to_string(domain)}}, "", /*pipe_stdin=*/true);
  hil::dds::Participant p("recorder_test");
  hil::dds::Writer<hil::msg::PlantTruth> w(p, hil::dds::topics::kTruth);
  hil::dds::Reader<hil::msg::FaultCommand> faults(p, hil::dds::topics::kFault);
  ASSERT_TRUE(w.wait_for_readers(1, 20s)) << rec.output();
  constexpr int kRows = 250;
  for (int k = 0; k < kRows; ++k) {
    hil::msg::PlantTruth t;
    t.stamp_ns(static_cast<uint64_t>(k) * 10'000'000ull);
    t.seq(k);
    t.x(std::vector<double>(k == 7 ? 3 : 4, 0.5 * k));  // one wrong-length sample: kept, padded with NaN
    t.hamiltonian_J(1000.0 - k);
    ASSERT_TRUE(w.write(t));
  }
  ASSERT_TRUE(w.wait_for_acknowledgments(10s));
  ASSERT_TRUE(faults.wait_for_writers(1, 20s));
  ASSERT_TRUE(rec.write_stdin("fault mpc freeze 0.2 1 2\n"));
  hil::msg::FaultCommand f;
  ASSERT_TRUE(faults.take(f, 10s));
  EXPECT_EQ(f.target(), "mpc");
  EXPECT_EQ(f.kind(), "freeze");
  EXPECT_DOUBLE_EQ(f.duration_s(), 0.2);
  EXPECT_EQ(f.parameters(), (std::vector<double>{1, 2}));
  EXPECT_EQ(f.stamp_ns(), (kRows - 1) * 10'000'000ull);  // "now": the last plant/truth stamp
  // A malformed scheduled fault is refused and publishes nothing; a valid one carries its own start time.
  ASSERT_TRUE(rec.write_stdin("fault_at -1 plant_sim:* sensor_dropout 0.05 1\n"));
  ASSERT_TRUE(rec.write_stdin("fault_at 0.75 plant_sim:* sensor_dropout 0.05 1\n"));
  ASSERT_TRUE(faults.take(f, 10s));
  EXPECT_EQ(f.target(), "plant_sim:*");
  EXPECT_EQ(f.kind(), "sensor_dropout");
  EXPECT_EQ(f.stamp_ns(), 750'000'000ull);
  EXPECT_DOUBLE_EQ(f.duration_s(), 0.05);
  EXPECT_EQ(f.parameters(), (std::vector<double>{1}));
  EXPECT_FALSE(faults.take(f, 500ms));
  ASSERT_TRUE(rec.write_stdin("stop\n"));
  ASSERT_EQ(rec.wait(20s), 0) << rec.output();

  size_t rows = 0, cols = 0;
  auto H = hil::record::read_mat_field(mat, "plant_truth", "hamiltonian_J", &rows, &cols);
  ASSERT_EQ(rows, static_cast<size_t>(kRows));
  EXPECT_EQ(H.front(), 1000.0);
  EXPECT_EQ(H.back(), 1000.0 - (kRows - 1));
  auto x = hil::record::read_mat_field(mat, "plant_truth", "x", &rows, &cols);
  ASSERT_EQ(cols, 4u);
  EXPECT_TRUE(std::isnan(x[3 * rows + 7]));
  EXPECT_EQ(x[3 * rows + 8], 4.0);
  auto fault_t = hil::record::read_mat_field(mat, "system_fault", "duration_s", &rows, &cols);
  EXPECT_EQ(rows, 2u);
  EXPECT_NE(rec.output().find("fault_at: expected T_S (>= 0) TARGET KIND DURATION_S"), std::string::npos)
      << rec.output();
  std::filesystem::remove(mat);
}

}  // namespace
