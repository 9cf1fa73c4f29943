// The recorder as a real process: every sample published reaches the HDF5 record, faults requested on its
// stdin go out on system/fault, and a stop closes the file; killed with SIGKILL mid-run, the record it leaves
// opens (h5py, SWMR read) and holds every sample it had more than a flush period before the kill.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "deploy/recorder/record_file.hpp"
#include "idl/dds.hpp"
#include "model/model_identity.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;

TEST(Recorder, RecordsEveryTruthSampleAndBridgesFaults) {
  const int domain = hil::test::unique_domain_id();
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  const std::string mat = "/tmp/hil_recorder_test_" + std::to_string(::getpid()) + ".h5";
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
  auto H = hil::record::read_column(mat, "plant_truth", "hamiltonian_J", &rows, &cols);
  ASSERT_EQ(rows, static_cast<size_t>(kRows));
  EXPECT_EQ(H.front(), 1000.0);
  EXPECT_EQ(H.back(), 1000.0 - (kRows - 1));
  auto x = hil::record::read_column(mat, "plant_truth", "x", &rows, &cols);
  ASSERT_EQ(cols, 4u);
  EXPECT_TRUE(std::isnan(x[3 * rows + 7]));
  EXPECT_EQ(x[3 * rows + 8], 4.0);
  auto fault_t = hil::record::read_column(mat, "system_fault", "duration_s", &rows, &cols);
  EXPECT_EQ(rows, 2u);
  EXPECT_NE(rec.output().find("fault_at: expected T_S (>= 0) TARGET KIND DURATION_S"), std::string::npos)
      << rec.output();
  std::filesystem::remove(mat);
}

}  // namespace

namespace {
std::string run_capture(const std::string& command) {
  std::string out;
  FILE* p = ::popen(command.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  ::pclose(p);
  return out;
}
}  // namespace

// SIGKILL mid-run (docs/recorder.md, "Streaming and crash safety"): the samples the recorder had a flush period (here 0.2 s)
// before the kill are in the file, which h5py opens in SWMR read mode; the model's names and the commit too.
TEST(Recorder, SigkillKeepsWhatWasFlushed) {
  const int domain = hil::test::unique_domain_id();
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  const std::string h5 = "/tmp/hil_recorder_kill_test_" + std::to_string(::getpid()) + ".h5";
  const std::string building = hil::test::source_dir() + "/deploy/buildings/example-portal.toml";
  std::filesystem::remove(h5);
  hil::test::ChildProcess rec({hil::test::bin_dir() + "/hil-recorder", "--out", h5, "--progress-period-s", "0",
                               "--flush-period-s", "0.2", "--building", building},
                              {{"HIL_DOMAIN_ID", std::to_string(domain)}}, "", /*pipe_stdin=*/true);
  hil::dds::Participant p("recorder_kill_test");
  hil::dds::Writer<hil::msg::ModelInfo> w_info(p, hil::dds::topics::kModelInfo);
  hil::dds::Writer<hil::msg::PlantTruth> w(p, hil::dds::topics::kTruth);
  ASSERT_TRUE(w.wait_for_readers(1, 20s)) << rec.output();
  ASSERT_TRUE(w_info.wait_for_readers(1, 20s)) << rec.output();
  hil::msg::ModelInfo mi;
  mi.building_hash(hil::model::file_hash(building));
  mi.actuator_names({"a1", "a2"});
  mi.sensor_names({"s1"});
  ASSERT_TRUE(w_info.write(mi));
  // Batch A: acknowledged by the recorder, then 1 s (five flush periods) before the kill: all of it must be there.
  constexpr int kA = 300, kB = 200;
  auto publish = [&](int k) {
    hil::msg::PlantTruth t;
    t.stamp_ns(static_cast<uint64_t>(k) * 1'000'000ull);
    t.seq(k);
    t.x(std::vector<double>(6, 0.25 * k));
    t.hamiltonian_J(1000.0 - k);
    return w.write(t);
  };
  for (int k = 0; k < kA; ++k) ASSERT_TRUE(publish(k));
  ASSERT_TRUE(w.wait_for_acknowledgments(10s));
  ASSERT_TRUE(w_info.wait_for_acknowledgments(10s));
  std::this_thread::sleep_for(1s);
  for (int k = kA; k < kA + kB; ++k) ASSERT_TRUE(publish(k));  // batch B: in flight at the kill
  rec.signal(SIGKILL);
  ASSERT_NE(rec.wait(10s), 0);

  // Read by h5py (python3-h5py) as a user would: SWMR read, since the writer never closed the file.
  const std::string script =
      "import sys, h5py, numpy as np\n"
      "f = h5py.File(sys.argv[1], 'r', swmr=True)\n"
      "seq = f['plant_truth/seq'][:]; x = f['plant_truth/x'][:]; H = f['plant_truth/hamiltonian_J'][:]\n"
      "ok = bool(np.array_equal(seq, np.arange(seq.size)) and np.allclose(x[:, 5], 0.25 * seq)\n"
      "          and np.allclose(H, 1000.0 - seq))\n"
      "mi = f['model_info']\n"
      "print('rows', seq.size, 'consistent', int(ok), 'width', x.shape[1], 'units', f['plant_truth/hamiltonian_J'].attrs['units'].decode(),\n"
      "      'actuators', ','.join(a.decode() for a in mi['actuator_names'][0]),\n"
      "      'dofs', mi['dof_names'].shape[1], 'commit', f.attrs['commit'].decode() != '')\n";
  const std::string py = h5 + ".py";
  { std::ofstream(py) << script; }
  const std::string out = run_capture("/usr/bin/python3 " + py + " " + h5 + " 2>&1");
  std::filesystem::remove(py);
  std::istringstream is(out);
  std::string k_rows, k_cons, k_width, k_units, k_act, k_dofs, k_commit, units, actuators, commit;
  int rows = -1, consistent = 0, width = 0, dofs = 0;
  is >> k_rows >> rows >> k_cons >> consistent >> k_width >> width >> k_units >> units >> k_act >> actuators >> k_dofs >>
      dofs >> k_commit >> commit;
  ASSERT_EQ(k_rows, "rows") << out;
  EXPECT_GE(rows, kA) << out;  // nothing of batch A lost
  EXPECT_LE(rows, kA + kB) << out;
  EXPECT_EQ(consistent, 1) << out;
  EXPECT_EQ(width, 6) << out;
  EXPECT_EQ(units, "J") << out;
  EXPECT_EQ(actuators, "a1,a2") << out;
  EXPECT_GT(dofs, 0) << out;  // the portal's DOF names, from --building (its hash matches model/info's)
  EXPECT_EQ(commit, "True") << out;
  std::filesystem::remove(h5);
}
