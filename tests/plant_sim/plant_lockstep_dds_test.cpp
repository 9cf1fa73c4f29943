// plant_sim over real DDS: the plant_sim process and an instant responder process (tests/plant_sim/
// instant_responder.cpp) in lockstep on their own domain. This test process records plant/truth and
// system/health. Checks: every tick arrives once and in order, the energy account closes in the published
// truth, a bad command is rejected with a health event, CAN mode (actuators/state) works (with the wind field
// and ground motion loaded), --forces zero answers every tick and applies none, and two runs with
// the same seed give bit-identical PlantTruth (a different seed does not).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "idl/dds.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
using hil::test::ChildProcess;

constexpr double kDurationS = 0.3;
constexpr int kTicks = 30;  // 0.3 s at the default 100 Hz: truths 0..30

struct PairRun {
  std::vector<hil::msg::PlantTruth> truths;
  std::vector<hil::msg::HealthEvent> health;
  std::string plant_output, responder_output;
  int plant_exit = -1, responder_exit = -1;
};

PairRun run_pair(const std::string& seed, std::vector<std::string> responder_args = {}, bool can = false,
                 const hil::msg::FaultCommand* fault = nullptr, std::vector<std::string> plant_args = {}) {
  const int domain = hil::test::unique_domain_id();
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  const std::map<std::string, std::string> env = {{"HIL_DOMAIN_ID", std::to_string(domain)}};
  PairRun run;
  hil::dds::Participant participant("plant_lockstep_dds_test");
  hil::dds::Reader<hil::msg::PlantTruth> truth(participant, hil::dds::topics::kTruth);
  hil::dds::Reader<hil::msg::HealthEvent> health(participant, hil::dds::topics::kHealth);
  hil::dds::Writer<hil::msg::FaultCommand> faults(participant, hil::dds::topics::kFault);
  // A fault stamped in the simulated future: it takes effect at that sim time whenever it arrives before.
  // Written before the plant starts (system/fault is transient local).
  if (fault) faults.write(*fault);
  std::vector<std::string> plant_argv = {hil::test::bin_dir() + "/plant_sim", "--building",
                                         hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml", "--seed", seed,
                                         "--duration-s", std::to_string(kDurationS), "--wait-truth-readers", "1",
                                         "--actuators", can ? "can" : "ideal", "--lockstep-timeout-ms", "5000",
                                         "--wait-fault-writers", fault ? "1" : "0", "--json"};
  plant_argv.insert(plant_argv.end(), plant_args.begin(), plant_args.end());
  ChildProcess plant(plant_argv, env);
  if (fault) {
    // The plant waits for its mpc/command writer before tick 0: the responder starts only once the plant's
    // reader has acknowledged the fault, so the sample is in its history before the run begins. (Matching
    // alone is not enough: the transient-local sample follows a heartbeat exchange, and the plant integrates
    // the whole 0.3 s in about 40 ms; failed in CI.)
    if (!faults.wait_for_readers(1, 60s)) ADD_FAILURE() << "plant_sim's system/fault reader never matched";
    if (!faults.wait_for_acknowledgments(30s)) ADD_FAILURE() << "plant_sim never acknowledged the fault";
  }
  std::vector<std::string> resp = {hil::test::bin_dir() + "/plant_instant_responder", "--gain", "2e7", "--ticks",
                                   std::to_string(kTicks), "--timeout-s", "60", "--answer", can ? "state" : "command"};
  resp.insert(resp.end(), responder_args.begin(), responder_args.end());
  ChildProcess responder(resp, env);
  const auto deadline = std::chrono::steady_clock::now() + 90s;
  hil::msg::PlantTruth t;
  while (run.truths.size() < kTicks + 1 && std::chrono::steady_clock::now() < deadline) {
    if (truth.take(t, 200ms)) {
      run.truths.push_back(t);
    } else if (!plant.running()) {
      while (truth.take(t, 1s)) run.truths.push_back(t);  // what was still in flight
      break;
    }
  }
  run.plant_exit = plant.wait(30s);
  run.responder_exit = responder.wait(30s);
  hil::msg::HealthEvent e;
  while (health.take(e, 500ms)) run.health.push_back(e);
  run.plant_output = plant.output();
  run.responder_output = responder.output();
  return run;
}

std::string json_line(const std::string& output) {
  const auto pos = output.rfind("{\"ticks\"");
  return pos == std::string::npos ? "" : output.substr(pos, output.find('\n', pos) - pos);
}

bool has_code(const PairRun& r, uint32_t code) {
  for (const auto& e : r.health)
    if (e.source() == "plant_sim" && e.code() == code) return true;
  return false;
}

void expect_complete(const PairRun& r, bool forces_act = true) {
  ASSERT_EQ(r.plant_exit, 0) << r.plant_output;
  ASSERT_EQ(r.responder_exit, 0) << r.responder_output;
  ASSERT_EQ(r.truths.size(), static_cast<size_t>(kTicks + 1)) << r.plant_output;
  for (size_t k = 0; k < r.truths.size(); ++k) {
    EXPECT_EQ(r.truths[k].seq(), k);
    EXPECT_EQ(r.truths[k].x().size(), 304u);
  }
  const auto& last = r.truths.back();
  const double h0 = r.truths.front().hamiltonian_J();
  const double residual = last.hamiltonian_J() + last.dissipated_J() - last.supplied_J() - last.external_J() - h0;
  // Without force changes (--forces zero) CVODES takes long steps and a tick's truth comes from its interpolant
  // between them: 1.7e-6 of H0 measured at the default tolerances, against about 1e-8 when forces change every tick.
  EXPECT_LT(std::abs(residual), (forces_act ? 1e-6 : 1e-5) * h0);
  if (forces_act) {
    EXPECT_NE(last.supplied_J(), 0.0) << "the responder's forces were applied";
  } else {
    for (const auto& t : r.truths) EXPECT_EQ(t.supplied_J(), 0.0) << "--forces zero: no force acts";
  }
  EXPECT_TRUE(has_code(r, 5000));
  EXPECT_TRUE(has_code(r, 5007));
}

TEST(PlantLockstepDds, TwoProcessesInLockstepWithABadCommandRejected) {
  const PairRun r = run_pair("3", {"--bad-tick", "7", "--bad-kind", "nan"});
  expect_complete(r);
  EXPECT_TRUE(has_code(r, 5001)) << "no health event for the NaN command";
  const std::string json = json_line(r.plant_output);
  EXPECT_NE(json.find("\"forces_rejected\":1,"), std::string::npos) << json;
  EXPECT_NE(json.find("\"lockstep_timeouts\":0,"), std::string::npos) << json;
}

// The run also carries plant_sim --forces zero (docs/plant_sim.md, "Continuous excitation"): every tick is still
// answered and accepted, no force acts.
TEST(PlantLockstepDds, FaultCommandOverDdsIsApplied) {
  hil::msg::FaultCommand fault;
  fault.stamp_ns(200000000);  // 0.2 s, two thirds into the run
  fault.target("plant_sim:*");
  fault.kind("sensor_dropout");
  fault.duration_s(0.05);
  const PairRun r = run_pair("3", {}, false, &fault, {"--forces", "zero"});
  expect_complete(r, /*forces_act=*/false);
  EXPECT_TRUE(has_code(r, 5004)) << r.plant_output;
  EXPECT_NE(json_line(r.plant_output).find("\"faults_applied\":1,"), std::string::npos) << r.plant_output;
  EXPECT_NE(json_line(r.plant_output).find("\"forces_accepted\":30,"), std::string::npos) << r.plant_output;
}

// The run also carries the continuous excitation's loads through the process's options (the wind field and
// Clough-Penzien ground motion): their work is in the account, which closes (expect_complete).
TEST(PlantLockstepDds, CanModeTakesForcesFromActuatorState) {
  const PairRun r = run_pair("3", {}, /*can=*/true, nullptr,
                             {"--wind-field", "--wind-components", "50", "--ground", "clough-penzien",
                              "--ground-rms-mps2", "2", "--ground-components", "200"});
  expect_complete(r);
  EXPECT_NE(json_line(r.plant_output).find("\"forces_accepted\":30,"), std::string::npos) << r.plant_output;
  EXPECT_NE(r.truths.back().external_J(), 0.0) << r.plant_output;
  EXPECT_NE(r.plant_output.find("Kaimal wind field with Davenport coherence"), std::string::npos) << r.plant_output;
  EXPECT_NE(r.plant_output.find("Clough-Penzien ground acceleration"), std::string::npos) << r.plant_output;
}

TEST(PlantLockstepDds, SameSeedGivesBitIdenticalTruth) {
  const PairRun a = run_pair("42"), b = run_pair("42"), c = run_pair("43");
  expect_complete(a);
  expect_complete(b);
  expect_complete(c);
  bool differs = false;
  for (size_t k = 0; k < a.truths.size(); ++k) {
    EXPECT_EQ(a.truths[k].stamp_ns(), b.truths[k].stamp_ns());
    EXPECT_EQ(a.truths[k].x(), b.truths[k].x()) << "tick " << k;
    EXPECT_EQ(a.truths[k].hamiltonian_J(), b.truths[k].hamiltonian_J());
    EXPECT_EQ(a.truths[k].supplied_J(), b.truths[k].supplied_J());
    EXPECT_EQ(a.truths[k].dissipated_J(), b.truths[k].dissipated_J());
    EXPECT_EQ(a.truths[k].external_J(), b.truths[k].external_J());
    EXPECT_EQ(a.truths[k].lateness_s(), b.truths[k].lateness_s());
    differs = differs || a.truths[k].x() != c.truths[k].x();
  }
  EXPECT_TRUE(differs) << "another seed (other sensor noise, fed back by the responder) must change the truth";
}

}  // namespace
