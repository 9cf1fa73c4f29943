// The mpc process over real DDS (its own domain; the test plays plant_sim and actuator_gw): it answers every
// state with a command within the limits; a cylinder reported faulty on actuators/state leaves the problem
// at the next period (commanded its measured force, HealthEvent 7003) and comes back when healthy (7004); a
// malformed actuators/state is rejected (7007) and changes nothing; a cylinder named faulty by an ERROR health
// event on actuators/health (HealthEvent::actuators) leaves the problem too and comes back on an INFO event
// naming it, while a warning changes nothing, an unknown name is reported (7009), and the same ERROR on
// system/health (which every process may publish) takes nothing out; after a stall only the newest of
// the queued states is answered (7010), and a rejected state stamped far ahead does not hide the next valid one.
// At start-up with --wait-command-readers it holds its first command until that many mpc/command readers
// matched, and when they do not come it warns (7011, naming the counts) and goes on.
#include <gtest/gtest.h>

#include <csignal>
#include <optional>
#include <thread>

#include "idl/dds.hpp"
#include "model/building.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;

class MpcProcess : public ::testing::Test {
 protected:
  void SetUp() override {
    model_ = hil::model::load_model(hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml");
    domain_ = hil::test::unique_domain_id();
    mpc_.emplace(std::vector<std::string>{hil::test::bin_dir() + "/mpc", "--building",
                                          hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml",
                                          "--state-source", "truth", "--control-rate-hz", "100", "--horizon-s",
                                          "0.5", "--solve-budget-ms", "1000", "--idle-exit-s", "20"},
                 std::map<std::string, std::string>{{"HIL_DOMAIN_ID", std::to_string(domain_)}});
    hil::dds::ParticipantOptions po;
    po.domain_id = domain_;
    participant_.emplace("mpc_process_test", po);
    truth_.emplace(*participant_, hil::dds::topics::kTruth);
    actuators_.emplace(*participant_, hil::dds::topics::kActuatorState);
    commands_.emplace(*participant_, hil::dds::topics::kCommand);
    health_.emplace(*participant_, hil::dds::topics::kHealth);
    monitor_.emplace(*participant_, hil::dds::topics::kActuatorHealth);
    bystander_.emplace(*participant_, hil::dds::topics::kHealth);
    ASSERT_TRUE(commands_->wait_for_writers(1, 120000ms)) << mpc_->output();
    ASSERT_TRUE(truth_->wait_for_readers(1, 60000ms)) << mpc_->output();
    ASSERT_TRUE(actuators_->wait_for_readers(1, 60000ms)) << mpc_->output();
  }

  // Publishes the state at tick k (the paper tower's initial deflection; `x` instead if given).
  bool publish_state(uint64_t k, std::optional<std::vector<double>> x = std::nullopt) {
    hil::msg::PlantTruth t;
    t.stamp_ns(k * 10'000'000ull);
    t.seq(k);
    t.x(x ? *x : std::vector<double>(model_.x0.data(), model_.x0.data() + model_.x0.size()));
    return truth_->write(t);
  }
  // Publishes the state at tick k and returns the command for it.
  std::optional<hil::msg::ActuatorCommand> command_for_tick(uint64_t k) {
    hil::msg::PlantTruth t;
    t.stamp_ns(k * 10'000'000ull);
    if (!publish_state(k)) return std::nullopt;
    hil::msg::ActuatorCommand c;
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < deadline)
      if (commands_->take(c, 200ms) && c.stamp_ns() == t.stamp_ns()) return c;
    return std::nullopt;
  }
  void publish_actuators(std::vector<uint8_t> status, std::vector<double> force_N) {
    hil::msg::ActuatorState s;
    s.stamp_ns(0);
    s.force_N(std::move(force_N));
    s.stroke_m(std::vector<double>(static_cast<size_t>(model_.n_inputs()), 0.0));
    s.status(std::move(status));
    ASSERT_TRUE(actuators_->write(s));
    std::this_thread::sleep_for(300ms);  // the mpc reads actuators/state before the next state sample
  }
  bool saw_health(uint32_t code) {
    hil::msg::HealthEvent e;
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (std::chrono::steady_clock::now() < deadline)
      if (health_->take(e, 100ms) && e.source() == "mpc" && e.code() == code) return true;
    return false;
  }

  hil::model::PhModel model_;
  int domain_ = 0;
  std::optional<hil::test::ChildProcess> mpc_;
  std::optional<hil::dds::Participant> participant_;
  std::optional<hil::dds::Writer<hil::msg::PlantTruth>> truth_;
  std::optional<hil::dds::Writer<hil::msg::ActuatorState>> actuators_;
  std::optional<hil::dds::Reader<hil::msg::ActuatorCommand>> commands_;
  std::optional<hil::dds::Reader<hil::msg::HealthEvent>> health_;
  std::optional<hil::dds::Writer<hil::msg::HealthEvent>> monitor_;  // actuator_gw's cylinder events
  std::optional<hil::dds::Writer<hil::msg::HealthEvent>> bystander_;  // any process on system/health
};

TEST_F(MpcProcess, FaultyCylinderLeavesTheProblemAndComesBack) {
  const size_t m = static_cast<size_t>(model_.n_inputs());
  const auto c0 = command_for_tick(1);
  ASSERT_TRUE(c0) << mpc_->output();
  ASSERT_EQ(c0->force_N().size(), m);
  for (size_t i = 0; i < m; ++i) EXPECT_LE(std::abs(c0->force_N()[i]), model_.u_max(static_cast<int>(i)));
  constexpr size_t kFaulty = 3;
  constexpr double kMeasured = 1234.0;
  ASSERT_GT(std::abs(c0->force_N()[kFaulty] - kMeasured), 1.0);  // the healthy plan differs from it

  // A malformed actuators/state (status byte with reserved bits) is rejected and changes nothing.
  publish_actuators(std::vector<uint8_t>(m, 0x38), std::vector<double>(m, 0.0));
  EXPECT_TRUE(saw_health(7007)) << mpc_->output();

  std::vector<uint8_t> status(m, 1);  // ACTIVE
  std::vector<double> force(m, 0.0);
  status[kFaulty] = 3;  // FAULT_HOLD
  force[kFaulty] = kMeasured;
  publish_actuators(status, force);
  const auto c1 = command_for_tick(2);
  ASSERT_TRUE(c1) << mpc_->output();
  EXPECT_DOUBLE_EQ(c1->force_N()[kFaulty], kMeasured);  // out of the problem: its measured force
  EXPECT_TRUE(saw_health(7003)) << mpc_->output();

  status[kFaulty] = 1;
  publish_actuators(status, std::vector<double>(m, 0.0));
  const auto c2 = command_for_tick(3);
  ASSERT_TRUE(c2) << mpc_->output();
  EXPECT_GT(std::abs(c2->force_N()[kFaulty] - kMeasured), 1.0);  // planned again
  EXPECT_TRUE(saw_health(7004)) << mpc_->output();
}

TEST_F(MpcProcess, ActuatorNamedFaultyOnActuatorHealthLeavesTheProblemAndComesBack) {
  const size_t m = static_cast<size_t>(model_.n_inputs());
  constexpr size_t kFaulty = 5;
  constexpr double kMeasured = -2345.0;
  const std::string name = model_.actuators[kFaulty].name;
  ASSERT_TRUE(monitor_->wait_for_readers(1, 60000ms)) << mpc_->output();
  std::vector<double> force(m, 0.0);
  force[kFaulty] = kMeasured;
  publish_actuators(std::vector<uint8_t>(m, 1), force);  // all ACTIVE: healthy by their status
  const auto c0 = command_for_tick(1);
  ASSERT_TRUE(c0) << mpc_->output();
  ASSERT_GT(std::abs(c0->force_N()[kFaulty] - kMeasured), 1.0);

  ASSERT_TRUE(bystander_->wait_for_readers(1, 60000ms)) << mpc_->output();
  auto event = [&](hil::msg::Severity severity, std::vector<std::string> actuators,
                   hil::dds::Writer<hil::msg::HealthEvent>* writer = nullptr) {
    hil::msg::HealthEvent e;
    e.source("actuator_gw");
    e.severity(severity);
    e.code(4242);
    e.text("test monitor");
    e.actuators(std::move(actuators));
    ASSERT_TRUE((writer ? writer : &*monitor_)->write(e));
    std::this_thread::sleep_for(300ms);  // the mpc reads the event before the next state sample
  };
  event(hil::msg::SEVERITY_WARNING, {name});  // a warning changes nothing
  const auto c1 = command_for_tick(2);
  ASSERT_TRUE(c1) << mpc_->output();
  EXPECT_GT(std::abs(c1->force_N()[kFaulty] - kMeasured), 1.0);
  event(hil::msg::SEVERITY_ERROR, {name}, &*bystander_);  // on system/health: changes nothing either
  const auto c1b = command_for_tick(3);
  ASSERT_TRUE(c1b) << mpc_->output();
  EXPECT_GT(std::abs(c1b->force_N()[kFaulty] - kMeasured), 1.0);

  event(hil::msg::SEVERITY_ERROR, {name, "no-such-actuator"});
  const auto c2 = command_for_tick(4);
  ASSERT_TRUE(c2) << mpc_->output();
  EXPECT_DOUBLE_EQ(c2->force_N()[kFaulty], kMeasured);  // out of the problem: its measured force
  EXPECT_TRUE(saw_health(7009)) << mpc_->output();  // reported first, while reading the event
  EXPECT_TRUE(saw_health(7003)) << mpc_->output();

  event(hil::msg::SEVERITY_INFO, {name});
  const auto c3 = command_for_tick(5);
  ASSERT_TRUE(c3) << mpc_->output();
  EXPECT_GT(std::abs(c3->force_N()[kFaulty] - kMeasured), 1.0);  // planned again
  EXPECT_TRUE(saw_health(7004)) << mpc_->output();
}

TEST_F(MpcProcess, AfterAStallOnlyTheNewestStateIsAnsweredAndABadStampHidesNothing) {
  ASSERT_TRUE(command_for_tick(1)) << mpc_->output();
  // A stall: the mpc is stopped while five states queue up.
  mpc_->signal(SIGSTOP);
  for (uint64_t k = 10; k <= 14; ++k) ASSERT_TRUE(publish_state(k));
  std::this_thread::sleep_for(500ms);
  mpc_->signal(SIGCONT);
  int answered = 0;
  bool newest = false;
  hil::msg::ActuatorCommand c;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline && !newest) {
    if (!commands_->take(c, 200ms)) continue;
    const uint64_t k = c.stamp_ns() / 10'000'000ull;
    if (k >= 10 && k <= 14) ++answered;
    newest = k == 14;
  }
  EXPECT_TRUE(newest) << mpc_->output();
  EXPECT_LT(answered, 5) << "every queued state was answered";
  EXPECT_TRUE(saw_health(7010)) << mpc_->output();

  // A malformed state stamped far ahead is answered with the previous command, then the next valid state
  // is answered as usual.
  ASSERT_TRUE(publish_state(1000, std::vector<double>(3, 0.0)));
  EXPECT_TRUE(saw_health(7001)) << mpc_->output();
  const auto next = command_for_tick(15);
  ASSERT_TRUE(next) << "the valid state after a bad one far ahead was ignored\n" << mpc_->output();
}

TEST(MpcStartup, WaitsForItsCommandReadersThenWarnsAndGoesOn) {
  const int domain = hil::test::unique_domain_id();
  const std::string building = hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml";
  const auto model = hil::model::load_model(building);
  hil::dds::ParticipantOptions po;
  po.domain_id = domain;
  hil::dds::Participant participant("mpc_startup_test", po);
  hil::dds::Writer<hil::msg::PlantTruth> truth(participant, hil::dds::topics::kTruth);
  hil::dds::Reader<hil::msg::ActuatorCommand> commands(participant, hil::dds::topics::kCommand);  // 1 of 2
  hil::dds::Reader<hil::msg::HealthEvent> health(participant, hil::dds::topics::kHealth);
  hil::test::ChildProcess mpc({hil::test::bin_dir() + "/mpc", "--building", building, "--state-source", "truth",
                               "--control-rate-hz", "100", "--horizon-s", "0.5", "--solve-budget-ms", "1000",
                               "--idle-exit-s", "20", "--wait-command-readers", "2", "--startup-timeout-s", "3"},
                              std::map<std::string, std::string>{{"HIL_DOMAIN_ID", std::to_string(domain)}});
  ASSERT_TRUE(truth.wait_for_readers(1, 120000ms)) << mpc.output();
  hil::msg::PlantTruth t;
  t.stamp_ns(10'000'000ull);
  t.seq(1);
  t.x(std::vector<double>(model.x0.data(), model.x0.data() + model.x0.size()));
  ASSERT_TRUE(truth.write(t));
  // The mpc waits the whole timeout (only this test's reader is there), then warns.
  hil::msg::HealthEvent e;
  bool warned = false;
  for (auto deadline = std::chrono::steady_clock::now() + 60s; !warned && std::chrono::steady_clock::now() < deadline;)
    warned = health.take(e, 100ms) && e.source() == "mpc" && e.code() == 7011;
  ASSERT_TRUE(warned) << mpc.output();
  EXPECT_EQ(e.severity(), hil::msg::SEVERITY_WARNING);
  // This test's reader is the one that matches (or, on a loaded machine, not even it yet): never both.
  EXPECT_TRUE(e.text().find("start-up: 1 of 2 expected mpc/command readers matched within 3 s") != std::string::npos ||
              e.text().find("start-up: 0 of 2 expected mpc/command readers matched within 3 s") != std::string::npos)
      << e.text();
  // Then it goes on: the state published while it waited is answered.
  hil::msg::ActuatorCommand c;
  bool answered = false;
  for (auto deadline = std::chrono::steady_clock::now() + 30s; !answered && std::chrono::steady_clock::now() < deadline;)
    answered = commands.take(c, 200ms) && c.stamp_ns() == t.stamp_ns();
  EXPECT_TRUE(answered) << mpc.output();
  EXPECT_NE(mpc.output().find("waiting up to 3.0 s for 2 mpc/command reader(s)"), std::string::npos) << mpc.output();
}

}  // namespace
