// The closed loop over CAN (issue: actuator_gw and cylinder_sim, vcan HIL): the paper's tower from its wind
// deflection over 1 s at 100 Hz, pH cost, the MPC on the plant's true state, lockstep. Run twice through
// hil-launch with real processes:
//   - ideal actuators (deploy/scenarios/ideal-truth.toml: plant_sim applies mpc/command), natively;
//   - the 28 cylinders over CAN (deploy/scenarios/can-truth.toml: mpc/command -> actuator_gw --lockstep ->
//     RPDO1 + SYNC on vcan0 -> cylinder_sim (force lag, rate limit, saturation) -> TPDO1 -> actuators/state
//     -> plant_sim --actuators can), actuator_gw and cylinder_sim in the scenario's rig host (a user-mode-linux
//     guest that owns vcan0, docs/rig-guest.md), the rest natively.
// From both records: the CAN run withdraws within 10 % of the ideal run, no command and no cylinder force
// outside the limits, the CAN run's record is complete (plant/truth and actuators/state, seq 0..100), and the
// forces the plant applied really came over the bus (integer newtons, lagging the commands).
//
// HIL_CAN_CLOSED_LOOP_ESTIMATOR=1 also runs the pair with the MHE estimator (ideal-estimator.toml vs
// can-estimator.toml); off by default to keep the test's wall time within CI's budget.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "deploy/recorder/record_file.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
namespace fs = std::filesystem;

constexpr double kMaxRelativeLoss = 0.10;     // the issue: within 10 % of the ideal-actuator run
constexpr std::size_t kTicks = 101;           // 1 s at 100 Hz, ticks 0..100
constexpr double kDuration_s = 1.0;
constexpr double kWireResolution_N = 1.0;     // TPDO1 carries the measured force in whole newtons
constexpr auto kIdealTimeout = 600s;
constexpr auto kCanTimeout = 900s;            // user-mode-linux on a loaded 2-core machine: about 100 s

struct Field {
  std::vector<double> data;  // column-major rows x cols
  size_t rows = 0, cols = 0;
  double at(size_t r, size_t c) const { return data[c * rows + r]; }
};

Field field(const std::string& mat, const std::string& table, const std::string& name) {
  Field f;
  f.data = hil::record::read_column(mat, table, name, &f.rows, &f.cols);
  return f;
}

struct Run {
  std::string mat;
  double initial_J = 0, withdrawn_J = 0, dissipated_J = 0, remaining_J = 0;
};

Run read_run(const fs::path& out) {
  Run r;
  r.mat = (out / "record.h5").string();
  const Field H = field(r.mat, "plant_truth", "hamiltonian_J");
  const Field sup = field(r.mat, "plant_truth", "supplied_J");
  const Field dis = field(r.mat, "plant_truth", "dissipated_J");
  if (H.data.empty() || sup.data.empty() || dis.data.empty()) return r;
  r.initial_J = H.data.front();
  r.remaining_J = H.data.back();
  r.withdrawn_J = -sup.data.back();
  r.dissipated_J = dis.data.back();
  return r;
}

// An output directory on the host's file system (the user-mode guest sees it; its own /tmp is a tmpfs).
fs::path out_dir(const std::string& tag) {
  const fs::path base = fs::absolute(fs::path(hil::test::bin_dir()) / ".." / "test-out");
  fs::create_directories(base);
  const fs::path out = base / ("can_closed_loop_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(out);
  return out;
}

Run launch(const std::string& scenario, const fs::path& out, bool over_vcan) {
  std::vector<std::string> argv;
  // hil-launch places the CAN side itself: in the scenario's rig host (a user-mode guest here, docs/rig-guest.md).
  argv.push_back(hil::test::bin_dir() + "/hil-launch");
  argv.push_back(hil::test::source_dir() + "/deploy/scenarios/" + scenario);
  argv.push_back("--out");
  argv.push_back(out.string());
  argv.push_back("--bin");
  argv.push_back(hil::test::bin_dir());
  hil::test::ChildProcess run(argv, {{"VCAN_RUN_TIMEOUT_S", "850"}});
  const int rc = run.wait(over_vcan ? kCanTimeout : kIdealTimeout);
  EXPECT_EQ(rc, 0) << scenario << ": hil-launch failed (exit " << rc << "); output:\n" << run.output();
  return read_run(out);
}

// Every sample finite and within model/info's limit (1e-9 relative tolerance, as the launcher's assertion).
void expect_within_limits(const std::string& mat, const std::string& table) {
  const Field f = field(mat, table, "force_N");
  const Field lim = field(mat, "model_info", "force_max_N");
  ASSERT_GT(f.rows, 0u) << table << ": no samples";
  ASSERT_EQ(lim.data.size(), f.cols) << "model/info has no force limit per actuator";
  for (size_t r = 0; r < f.rows; ++r)
    for (size_t c = 0; c < f.cols; ++c) {
      ASSERT_TRUE(std::isfinite(f.at(r, c))) << table << " sample " << r << " actuator " << c;
      ASSERT_LE(std::abs(f.at(r, c)), lim.data[c] * (1 + 1e-9)) << table << " sample " << r << " actuator " << c;
    }
}

// seq 0..n-1 each exactly once and the record reaches the end of the run.
void expect_complete(const std::string& mat, const std::string& table) {
  const Field seq = field(mat, table, "seq");
  const Field t = field(mat, table, "t_s");
  ASSERT_EQ(seq.data.size(), kTicks) << table;
  std::vector<bool> seen(kTicks, false);
  for (double s : seq.data) {
    ASSERT_GE(s, 0.0) << table;
    ASSERT_LT(s, static_cast<double>(kTicks)) << table;
    ASSERT_FALSE(seen[static_cast<size_t>(s)]) << table << ": seq " << s << " twice";
    seen[static_cast<size_t>(s)] = true;
  }
  double t_max = 0.0;
  for (double v : t.data) t_max = std::max(t_max, v);
  EXPECT_GE(t_max, kDuration_s - 1e-9) << table;
}

void print_table(const std::string& what, const Run& ideal, const Run& can) {
  std::printf("| %s | withdrawn | dissipated | remaining | initial |\n|---|---|---|---|---|\n", what.c_str());
  for (const auto& [name, r] : {std::pair<const char*, const Run&>{"ideal actuators", ideal}, {"CAN (vcan0)", can}})
    std::printf("| %s | %.1f J | %.1f J | %.3g J | %.1f J |\n", name, r.withdrawn_J, r.dissipated_J, r.remaining_J,
                r.initial_J);
  std::printf("CAN / ideal withdrawn: %.4f\n", can.withdrawn_J / ideal.withdrawn_J);
}

void compare(const std::string& ideal_scenario, const std::string& can_scenario, const std::string& tag) {
  const fs::path ideal_out = out_dir(tag + "_ideal");
  const fs::path can_out = out_dir(tag + "_can");
  const Run ideal = launch(ideal_scenario, ideal_out, false);
  const Run can = launch(can_scenario, can_out, true);
  print_table(tag, ideal, can);

  ASSERT_GT(ideal.withdrawn_J, 0.0) << "the ideal run withdrew nothing: " << ideal_out;
  EXPECT_NEAR(can.initial_J, ideal.initial_J, 1e-9 * ideal.initial_J) << "not the same initial state";
  EXPECT_GE(can.withdrawn_J, (1.0 - kMaxRelativeLoss) * ideal.withdrawn_J)
      << "the CAN run withdraws more than 10 % less than the ideal one";
  EXPECT_LT(can.remaining_J, 0.01 * can.initial_J);

  expect_within_limits(can.mat, "mpc_command");
  expect_within_limits(can.mat, "actuators_state");
  expect_within_limits(ideal.mat, "mpc_command");
  expect_complete(can.mat, "plant_truth");
  expect_complete(can.mat, "actuators_state");
  expect_complete(can.mat, "mpc_command");

  // The forces came over the bus: whole newtons (TPDO1), and the cylinders' lag makes them differ from the
  // commands of the same stamp.
  const Field state = field(can.mat, "actuators_state", "force_N");
  const Field state_seq = field(can.mat, "actuators_state", "seq");
  const Field command = field(can.mat, "mpc_command", "force_N");
  const Field command_seq = field(can.mat, "mpc_command", "seq");
  ASSERT_EQ(state.cols, command.cols);
  std::vector<size_t> command_row(kTicks, command.rows);
  for (size_t r = 0; r < command.rows; ++r) command_row[static_cast<size_t>(command_seq.data[r])] = r;
  double max_lag_N = 0.0;
  for (size_t r = 0; r < state.rows; ++r) {
    const size_t rc = command_row[static_cast<size_t>(state_seq.data[r])];
    ASSERT_LT(rc, command.rows) << "actuators/state seq " << state_seq.data[r] << " without its command";
    for (size_t c = 0; c < state.cols; ++c) {
      EXPECT_EQ(state.at(r, c), std::round(state.at(r, c) / kWireResolution_N) * kWireResolution_N);
      max_lag_N = std::max(max_lag_N, std::abs(state.at(r, c) - command.at(rc, c)));
    }
  }
  EXPECT_GT(max_lag_N, 10 * kWireResolution_N) << "cylinder forces equal the commands: no cylinder dynamics?";
  std::printf("largest |cylinder force - command| at the same stamp: %.0f N\n", max_lag_N);

  fs::remove_all(ideal_out);
  if (!::testing::Test::HasFailure()) fs::remove_all(can_out);  // kept for the report and logs otherwise
}

TEST(CanClosedLoop, TruthStateWithdrawsWithinTenPercentOfIdealActuators) {
  compare("ideal-truth.toml", "can-truth.toml", "truth");
}

TEST(CanClosedLoop, EstimatorWithdrawsWithinTenPercentOfIdealActuators) {
  const char* on = std::getenv("HIL_CAN_CLOSED_LOOP_ESTIMATOR");
  if (!on || std::string(on) != "1") GTEST_SKIP() << "set HIL_CAN_CLOSED_LOOP_ESTIMATOR=1 to run the estimator pair";
  compare("ideal-estimator.toml", "can-estimator.toml", "estimator");
}

}  // namespace
