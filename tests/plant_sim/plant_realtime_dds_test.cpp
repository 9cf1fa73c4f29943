// plant_sim in real time over real DDS: the plant_sim process (--mode realtime) and the instant responder
// process on their own domain; this test process records plant/truth, plant/sensors and system/health.
//
// Only properties that a loaded machine cannot break are asserted (no timing thresholds):
//  - the run ends by itself at --duration-s with exit code 0, every PlantTruth arrives once and in order
//    (plant/truth is reliable and transient local with a history deeper than the run), stamps t_k = k Tc;
//  - real-time pacing: a tick is never published before its deadline, so the wall time since the plant was
//    started is at least the stamp of every truth received, and the summary's wall time is at least the
//    simulated time; simulated time advances with wall time within a generous factor;
//  - lateness is measured and published: PlantTruth::lateness_s is finite and >= 0 on every tick, the summary's
//    max and mean lateness are finite, >= 0 and consistent with the published values (max >= every one, mean
//    <= max);
//  - sensor frames arrive with monotone stamps and seq = stamp / sensor period;
//  - the responder's forces were applied (accepted > 0) and the published energy account closes (to 1e-6 of H0
//    per simulated second).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "idl/dds.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
using hil::test::ChildProcess;

constexpr double kDurationS = 4.0;
constexpr double kControlHz = 100.0;
constexpr double kSensorHz = 1000.0;
constexpr uint64_t kControlPeriodNs = 10000000;
constexpr uint64_t kSensorPeriodNs = 1000000;
constexpr int kTicks = 400;  // 4 s at 100 Hz: truths 0..400
// Wall time may exceed simulated time by this factor (plus discovery and start-up) before the test calls the
// pacing broken: generous on purpose, a loaded machine only makes the plant late, never early.
constexpr double kGenerousWallFactor = 20.0;

double json_number(const std::string& json, const std::string& key) {
  const std::regex re("\"" + key + "\":(-?[0-9.eE+-]+|nan|inf|-inf)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) return std::nan("");
  return std::stod(m[1].str());
}

std::string json_line(const std::string& output) {
  const auto pos = output.rfind("{\"ticks\"");
  return pos == std::string::npos ? "" : output.substr(pos, output.find('\n', pos) - pos);
}

TEST(PlantRealtimeDds, PacesOnTheWallClockAndPublishesLateness) {
  const int domain = hil::test::unique_domain_id();
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  const std::map<std::string, std::string> env = {{"HIL_DOMAIN_ID", std::to_string(domain)}};
  hil::dds::Participant participant("plant_realtime_dds_test");
  hil::dds::Reader<hil::msg::PlantTruth> truth(participant, hil::dds::topics::kTruth);
  hil::dds::Reader<hil::msg::SensorFrame> frames(participant, hil::dds::topics::kSensors);
  hil::dds::Reader<hil::msg::HealthEvent> health(participant, hil::dds::topics::kHealth);

  ChildProcess responder({hil::test::bin_dir() + "/plant_instant_responder", "--gain", "2e7", "--ticks", "-1",
                          "--timeout-s", std::to_string(kDurationS + 60.0)},
                         env);
  const auto plant_started = std::chrono::steady_clock::now();
  ChildProcess plant({hil::test::bin_dir() + "/plant_sim", "--building",
                      hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml", "--mode", "realtime",
                      "--duration-s", std::to_string(kDurationS), "--control-rate-hz", std::to_string(kControlHz),
                      "--sensor-rate-hz", std::to_string(kSensorHz), "--seed", "5", "--json"},
                     env);

  struct Received {
    hil::msg::PlantTruth truth;
    double wall_since_start_s;
  };
  std::vector<Received> truths;
  std::vector<hil::msg::SensorFrame> sensor_frames;
  const auto deadline = plant_started + std::chrono::duration<double>(kGenerousWallFactor * kDurationS + 120.0);
  hil::msg::PlantTruth t;
  hil::msg::SensorFrame f;
  auto drain_frames = [&] {
    while (frames.take(f)) sensor_frames.push_back(f);
  };
  while (truths.size() < kTicks + 1 && std::chrono::steady_clock::now() < deadline) {
    drain_frames();
    if (truth.take(t, 50ms)) {
      const std::chrono::duration<double> since = std::chrono::steady_clock::now() - plant_started;
      truths.push_back({t, since.count()});
    } else if (!plant.running()) {
      while (truth.take(t, 1s)) {
        const std::chrono::duration<double> since = std::chrono::steady_clock::now() - plant_started;
        truths.push_back({t, since.count()});
      }
      break;
    }
  }
  const int plant_exit = plant.wait(60s);
  drain_frames();
  std::vector<hil::msg::HealthEvent> events;
  hil::msg::HealthEvent e;
  while (health.take(e, 500ms)) events.push_back(e);
  responder.wait(1s);  // it runs until its timeout; the destructor stops it
  const std::string out = plant.output();

  // The run ended by itself at --duration-s.
  ASSERT_EQ(plant_exit, 0) << out;
  const std::string json = json_line(out);
  ASSERT_FALSE(json.empty()) << out;
  EXPECT_EQ(json_number(json, "ticks"), kTicks + 1) << json;
  EXPECT_DOUBLE_EQ(json_number(json, "simulated_s"), kDurationS) << json;
  EXPECT_EQ(json_number(json, "lockstep_timeouts"), 0) << json;

  // Every truth, in order, with stamps on the control grid.
  ASSERT_EQ(truths.size(), static_cast<size_t>(kTicks + 1)) << out;
  for (size_t k = 0; k < truths.size(); ++k) {
    ASSERT_EQ(truths[k].truth.seq(), k);
    ASSERT_EQ(truths[k].truth.stamp_ns(), k * kControlPeriodNs);
  }

  // Real-time pacing: never early (a lower bound that load cannot break), and not absurdly slow.
  const double wall_s = json_number(json, "wall_s");
  EXPECT_GE(wall_s, kDurationS) << "the plant finished before the wall clock reached the simulated time";
  EXPECT_LT(wall_s, kGenerousWallFactor * kDurationS + 60.0) << "simulated time does not advance with wall time";
  for (const auto& r : truths) {
    const double stamp_s = static_cast<double>(r.truth.stamp_ns()) * 1e-9;
    ASSERT_GE(r.wall_since_start_s, stamp_s) << "truth " << r.truth.seq() << " arrived before its deadline";
  }

  // Lateness: measured and published, finite and non-negative, consistent with the summary.
  const double max_late = json_number(json, "max_lateness_s"), mean_late = json_number(json, "mean_lateness_s");
  ASSERT_TRUE(std::isfinite(max_late) && std::isfinite(mean_late)) << json;
  EXPECT_GE(mean_late, 0.0);
  EXPECT_LE(mean_late, max_late);
  double max_published = 0.0;
  for (const auto& r : truths) {
    ASSERT_TRUE(std::isfinite(r.truth.lateness_s())) << "tick " << r.truth.seq();
    ASSERT_GE(r.truth.lateness_s(), 0.0) << "tick " << r.truth.seq();
    max_published = std::max(max_published, r.truth.lateness_s());
  }
  EXPECT_LE(max_published, max_late) << "the summary's max lateness must cover every published one";
  EXPECT_GT(max_published + mean_late, 0.0) << "a real-time run cannot be exactly on time at every tick";

  // Sensor frames: at least some, monotone stamps, seq = stamp / period.
  ASSERT_FALSE(sensor_frames.empty());
  for (size_t i = 0; i < sensor_frames.size(); ++i) {
    EXPECT_EQ(sensor_frames[i].stamp_ns(), sensor_frames[i].seq() * kSensorPeriodNs);
    if (i > 0) {
      ASSERT_GT(sensor_frames[i].stamp_ns(), sensor_frames[i - 1].stamp_ns()) << "frame " << i;
    }
  }

  // The responder's forces were applied; the published energy account closes.
  // (Some inputs may expire under load: rejections are not asserted either way.)
  EXPECT_GT(json_number(json, "forces_accepted"), 0) << json;
  const auto& last = truths.back().truth;
  const double h0 = truths.front().truth.hamiltonian_J();
  // The account's error grows with every force change (each restarts the integrator), and in real time under
  // load late commands expire and toggle the forces to zero and back: the bound is the 1e-6 of H0 per
  // simulated second of the paper's 1 s run, times this run's 4 s (CI measured 1.14e-6 H0 once; idle 1.4e-7).
  EXPECT_LT(std::abs(last.hamiltonian_J() + last.dissipated_J() - last.supplied_J() - last.external_J() - h0),
            1e-6 * h0 * kDurationS);
  EXPECT_NE(last.supplied_J(), 0.0);

  // The run's health events: started and finished (5005 late depends on the machine's load: not asserted).
  auto count = [&](uint32_t code) {
    return std::count_if(events.begin(), events.end(),
                         [&](const hil::msg::HealthEvent& h) { return h.source() == "plant_sim" && h.code() == code; });
  };
  EXPECT_EQ(count(5000), 1) << out;
  EXPECT_EQ(count(5007), 1) << out;
  EXPECT_EQ(count(5006), 0) << "the responder matched: no start-up warning";
}

// Without peers, a real-time plant waits --startup-timeout-s for them, then starts its clock anyway with a
// 5006 warning and runs to the end (the uncontrolled structure); lockstep would exit 5 (peers_missing) instead.
TEST(PlantRealtimeDds, StartsWithoutPeersAfterTheStartupTimeoutWithAWarning) {
  const int domain = hil::test::unique_domain_id();
  const std::map<std::string, std::string> env = {{"HIL_DOMAIN_ID", std::to_string(domain)}};
  const auto started = std::chrono::steady_clock::now();
  ChildProcess plant({hil::test::bin_dir() + "/plant_sim", "--building",
                      hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml", "--mode", "realtime",
                      "--duration-s", "0.3", "--startup-timeout-s", "1", "--json"},
                     env);
  ASSERT_EQ(plant.wait(60s), 0) << plant.output();
  const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - started;
  const std::string out = plant.output();
  EXPECT_GE(wall.count(), 1.3) << "it waited for the peers, then ran 0.3 s of real time";
  EXPECT_NE(out.find("real time start-up: the peers did not match within 1 s"), std::string::npos) << out;
  EXPECT_NE(out.find("the real-time clock starts without them"), std::string::npos) << out;
  EXPECT_EQ(json_number(json_line(out), "ticks"), 31) << out;
  EXPECT_EQ(json_number(json_line(out), "forces_accepted"), 0) << out;
}

}  // namespace
