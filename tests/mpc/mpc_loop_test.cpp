// The mpc process's logic (mpc/mpc_loop.hpp) through a fake MpcIo, with the real controller on a small
// synthetic frame: joining a running loop, answering every stamp once (duplicates, a restarted estimator's
// replay, rejected samples), draining the state queue after a stall, the availability of the actuators
// (actuators/state status, actuators/health events), and the end of a run (duration, idle, stop, model/info
// mismatch, the summary). No DDS, no processes: a unit test, run under the sanitizers too.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <iterator>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "idl/actuator_status.hpp"
#include "idl/health.hpp"
#include "mpc/mpc_loop.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace {
using hil::mpc::MpcLoop;
using hil::mpc::MpcLoopConfig;
using Poll = hil::mpc::MpcLoop::Poll;
using namespace std::chrono_literals;

constexpr uint64_t kPeriodNs = 10'000'000;  // 100 Hz

class FakeIo final : public hil::mpc::MpcIo {
 public:
  // Inputs the test queues.
  std::deque<hil::msg::StateEstimate> states;
  std::deque<hil::msg::ActuatorState> actuator_states;
  std::deque<hil::msg::HealthEvent> actuator_health;
  std::optional<std::string> mismatch;  // returned once by model_info_mismatch()
  std::chrono::steady_clock::time_point clock{};
  int polls_before_stop = -1;  // stop_requested() true after this many calls (-1: never)
  // What the loop did.
  std::vector<hil::msg::ActuatorCommand> commands;
  std::vector<hil::msg::MpcDiagnostics> diagnostics;
  std::vector<hil::msg::HealthEvent> health;
  int state_waits = 0, command_flushes = 0;

  std::optional<std::string> model_info_mismatch() override { return std::exchange(mismatch, std::nullopt); }
  bool next_actuator_state(hil::msg::ActuatorState& s) override { return pop(actuator_states, s); }
  bool next_actuator_health(hil::msg::HealthEvent& e) override { return pop(actuator_health, e); }
  bool next_state(hil::msg::StateEstimate& s, std::chrono::milliseconds wait) override {
    if (wait.count() > 0) ++state_waits;
    return pop(states, s);
  }
  void publish_command(const hil::msg::ActuatorCommand& c) override { commands.push_back(c); }
  void publish_diagnostics(const hil::msg::MpcDiagnostics& d) override { diagnostics.push_back(d); }
  void publish_health(const hil::msg::HealthEvent& e) override { health.push_back(e); }
  std::chrono::steady_clock::time_point now() override { return clock; }
  bool stop_requested() override { return polls_before_stop >= 0 && polls_before_stop-- == 0; }
  void flush_commands() override { ++command_flushes; }

  std::vector<hil::msg::HealthEvent> events(uint32_t code) const {
    std::vector<hil::msg::HealthEvent> out;
    std::copy_if(health.begin(), health.end(), std::back_inserter(out), [&](const auto& e) { return e.code() == code; });
    return out;
  }

 private:
  template <class T>
  static bool pop(std::deque<T>& q, T& out) {
    if (q.empty()) return false;
    out = q.front();
    q.pop_front();
    return true;
  }
};

class MpcLoopTest : public ::testing::Test {
 protected:
  MpcLoopTest() : frame_(make_frame()), controller_(frame_.model, config()) {}

  static hil::mpc::test::SyntheticFrame make_frame() {
    auto f = hil::mpc::test::make_shear_frame(2);  // 4 actuators, 8 states
    for (int i = 0; i < f.model.n_inputs(); ++i) {
      hil::model::ActuatorInfo a;
      a.name = std::to_string(i);
      a.name.insert(0, 1, 'a');  // not "a" + to_string(i): a GCC 12 -Wrestrict false positive
      f.model.actuators.push_back(a);
    }
    return f;
  }
  static hil::mpc::MpcConfig config() {
    hil::mpc::MpcConfig c;
    c.control_period_s = 1e-9 * kPeriodNs;
    c.horizon_steps = 10;
    c.solve_budget_s = 10.0;  // generous: the test checks behaviour, not speed
    c.plan_rows = 2;
    return c;
  }
  const hil::model::PhModel& model() const { return frame_.model; }
  int m() const { return model().n_inputs(); }
  std::size_t n_state() const { return static_cast<std::size_t>(model().n_state()); }

  hil::msg::StateEstimate state(uint64_t stamp_ns, double scale = 1.0) const {
    hil::msg::StateEstimate e;
    e.stamp_ns(stamp_ns);
    e.seq(stamp_ns / kPeriodNs);
    const Eigen::VectorXd x = scale * model().x0;
    e.x(std::vector<double>(x.data(), x.data() + x.size()));
    return e;
  }
  hil::msg::StateEstimate bad_state(uint64_t stamp_ns) const {
    auto e = state(stamp_ns);
    e.x()[0] = std::numeric_limits<double>::quiet_NaN();
    return e;
  }
  hil::msg::ActuatorState actuators(std::vector<uint8_t> status, std::vector<double> force_N) const {
    hil::msg::ActuatorState s;
    s.stamp_ns(0);
    s.force_N(std::move(force_N));
    s.stroke_m(std::vector<double>(static_cast<std::size_t>(m()), 0.0));
    s.status(std::move(status));
    return s;
  }
  hil::msg::ActuatorState all_active() const {
    return actuators(std::vector<uint8_t>(static_cast<std::size_t>(m()), 1), std::vector<double>(static_cast<std::size_t>(m()), 0.0));
  }
  static hil::msg::HealthEvent cylinder_event(hil::msg::Severity severity, std::vector<std::string> names,
                                              const std::string& source = "actuator_gw") {
    return hil::dds::health_event(0, source, severity, 814, "test", names);
  }
  // Polls once with `s` queued; returns the poll's verdict.
  Poll answer(MpcLoop& loop, FakeIo& io, hil::msg::StateEstimate s) {
    io.states.push_back(std::move(s));
    return loop.poll(io);
  }

  hil::mpc::test::SyntheticFrame frame_;
  hil::mpc::MpcController controller_;
};

// --- join -------------------------------------------------------------------------------------------------

TEST_F(MpcLoopTest, JoinsARunningLoopAndAnswersItsFirstStateWhateverTheStamp) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  EXPECT_EQ(loop.poll(io), Poll::kContinue);  // nothing queued: nothing sent
  EXPECT_TRUE(io.commands.empty());
  EXPECT_EQ(io.state_waits, 1);
  const uint64_t t = 500 * kPeriodNs + 7;  // 5 s into a running loop, not on the mpc's own grid
  ASSERT_EQ(answer(loop, io, state(t)), Poll::kContinue);
  ASSERT_EQ(io.commands.size(), 1u);
  const auto& c = io.commands[0];
  EXPECT_EQ(c.stamp_ns(), t);
  EXPECT_EQ(c.seq(), 0u);
  EXPECT_EQ(c.valid_until_ns(), t + 2 * kPeriodNs);
  ASSERT_EQ(c.force_N().size(), static_cast<std::size_t>(m()));
  double max_force = 0.0;
  for (int i = 0; i < m(); ++i) {
    EXPECT_LE(std::abs(c.force_N()[static_cast<std::size_t>(i)]), model().u_max(i));
    max_force = std::max(max_force, std::abs(c.force_N()[static_cast<std::size_t>(i)]));
  }
  EXPECT_GT(max_force, 0.0);  // the deflected frame is controlled
  // Two planned rows for a late next command (docs/mpc.md, "Planned inputs"), each within the limits.
  EXPECT_EQ(c.plan_step_ns(), kPeriodNs);
  ASSERT_EQ(c.plan_force_N().size(), 2u * static_cast<std::size_t>(m()));
  for (std::size_t k = 0; k < c.plan_force_N().size(); ++k)
    EXPECT_LE(std::abs(c.plan_force_N()[k]), model().u_max(static_cast<int>(k % static_cast<std::size_t>(m()))));
  EXPECT_NE(c.plan_force_N(), std::vector<double>(c.plan_force_N().size(), 0.0));
  ASSERT_EQ(io.diagnostics.size(), 1u);
  EXPECT_EQ(io.diagnostics[0].stamp_ns(), t);
  EXPECT_NE(io.diagnostics[0].status(), 2);
  EXPECT_EQ(loop.last_answered_ns(), t);
  EXPECT_TRUE(io.health.empty());
}

TEST_F(MpcLoopTest, AModelInfoMismatchArrivingLateEndsTheRunWithoutAnotherCommand) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  ASSERT_EQ(answer(loop, io, state(kPeriodNs)), Poll::kContinue);
  ASSERT_EQ(io.commands.size(), 1u);
  io.mismatch = "matrix hash differs";
  io.states.push_back(state(2 * kPeriodNs));
  io.polls_before_stop = 10;
  const auto summary = loop.run(io);
  ASSERT_TRUE(summary.model_mismatch);
  EXPECT_EQ(*summary.model_mismatch, "matrix hash differs");
  EXPECT_EQ(io.commands.size(), 1u);  // the queued state is not answered
  EXPECT_EQ(io.states.size(), 1u);    // not even taken
  EXPECT_EQ(io.command_flushes, 0);   // the caller stops at once
  EXPECT_EQ(summary.commands, 1u);
  // It stays stopped.
  EXPECT_EQ(loop.poll(io), Poll::kModelMismatch);
  EXPECT_EQ(io.commands.size(), 1u);
}

// --- answer once: duplicates, a restarted estimator, rejected samples -------------------------------------

TEST_F(MpcLoopTest, EveryStampIsAnsweredOnceAndAReplayAfterARestartIsIgnored) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  for (uint64_t k = 1; k <= 3; ++k) ASSERT_EQ(answer(loop, io, state(k * kPeriodNs)), Poll::kContinue);
  ASSERT_EQ(io.commands.size(), 3u);
  answer(loop, io, state(3 * kPeriodNs));  // a DDS resend of the newest
  EXPECT_EQ(io.commands.size(), 3u);
  // A restarted estimator sends again the ticks the mpc has answered: none gets a command ...
  for (uint64_t k = 1; k <= 3; ++k) answer(loop, io, state(k * kPeriodNs));
  EXPECT_EQ(io.commands.size(), 3u);
  // ... and the next new tick does, seq continuing.
  answer(loop, io, state(4 * kPeriodNs));
  ASSERT_EQ(io.commands.size(), 4u);
  EXPECT_EQ(io.commands.back().stamp_ns(), 4 * kPeriodNs);
  EXPECT_EQ(io.commands.back().seq(), 3u);
  EXPECT_EQ(loop.summary().commands, 4u);
  EXPECT_TRUE(io.events(hil::mpc::kHealthMpcBadState).empty());
}

TEST_F(MpcLoopTest, ARejectedStateIsAnsweredWithThePreviousCommandButDoesNotCountAsAnswered) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  answer(loop, io, state(kPeriodNs));
  ASSERT_EQ(io.commands.size(), 1u);
  const std::vector<double> previous = io.commands[0].force_N();

  answer(loop, io, bad_state(2 * kPeriodNs));
  ASSERT_EQ(io.commands.size(), 2u);
  EXPECT_EQ(io.commands[1].stamp_ns(), 2 * kPeriodNs);  // the plant may wait for this tick
  EXPECT_EQ(io.commands[1].force_N(), previous);
  EXPECT_TRUE(io.commands[1].plan_force_N().empty());  // a repeated command carries no plan
  EXPECT_EQ(io.commands[1].plan_step_ns(), 0u);
  EXPECT_EQ(io.diagnostics[1].status(), 2);
  ASSERT_EQ(io.events(hil::mpc::kHealthMpcBadState).size(), 1u);
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcBadState)[0].severity(), hil::msg::SEVERITY_ERROR);
  EXPECT_EQ(loop.last_answered_ns(), kPeriodNs);

  // A valid state of the same tick is still answered, by a solve (a different state, a different command).
  answer(loop, io, state(2 * kPeriodNs, 0.5));
  ASSERT_EQ(io.commands.size(), 3u);
  EXPECT_EQ(io.commands[2].stamp_ns(), 2 * kPeriodNs);
  EXPECT_NE(io.diagnostics[2].status(), 2);
  EXPECT_EQ(loop.last_answered_ns(), 2 * kPeriodNs);

  // A rejected sample stamped far ahead hides nothing after it.
  answer(loop, io, bad_state(uint64_t{1} << 62));
  ASSERT_EQ(io.commands.size(), 4u);
  answer(loop, io, state(3 * kPeriodNs));
  ASSERT_EQ(io.commands.size(), 5u);
  EXPECT_EQ(io.commands[4].stamp_ns(), 3 * kPeriodNs);
  EXPECT_NE(io.diagnostics[4].status(), 2);
  EXPECT_EQ(loop.summary().bad_states, 2u);
}

// --- the queue after a stall --------------------------------------------------------------------------------

TEST_F(MpcLoopTest, AfterAStallOnlyTheNewestQueuedStateIsAnsweredAndTheOthersAreReported) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  answer(loop, io, state(kPeriodNs));
  // Queued out of order: the newest by stamp wins, not the last to arrive.
  for (uint64_t k : {2, 3, 6, 4, 5}) io.states.push_back(state(k * kPeriodNs));
  ASSERT_EQ(loop.poll(io), Poll::kContinue);
  EXPECT_TRUE(io.states.empty());  // drained in one poll
  ASSERT_EQ(io.commands.size(), 2u);
  EXPECT_EQ(io.commands[1].stamp_ns(), 6 * kPeriodNs);
  const auto skipped = io.events(hil::mpc::kHealthMpcStatesSkipped);
  ASSERT_EQ(skipped.size(), 1u);
  EXPECT_EQ(skipped[0].severity(), hil::msg::SEVERITY_WARNING);
  EXPECT_EQ(skipped[0].stamp_ns(), 6 * kPeriodNs);
  EXPECT_NE(skipped[0].text().find("4 other queued"), std::string::npos) << skipped[0].text();
  EXPECT_EQ(loop.summary().skipped_states, 4u);
  // The skipped ones are not answered later either (older than the answered one).
  for (uint64_t k : {2, 3}) answer(loop, io, state(k * kPeriodNs));
  EXPECT_EQ(io.commands.size(), 2u);
}

TEST_F(MpcLoopTest, EveryRejectedSampleOfTheQueueIsReportedAndANewerBadOneDoesNotWin) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  io.states = {bad_state(kPeriodNs), state(2 * kPeriodNs), state(3 * kPeriodNs), bad_state(4 * kPeriodNs),
               bad_state(5 * kPeriodNs)};
  loop.poll(io);
  ASSERT_EQ(io.commands.size(), 1u);
  EXPECT_EQ(io.commands[0].stamp_ns(), 3 * kPeriodNs);  // the newest valid one
  EXPECT_NE(io.diagnostics[0].status(), 2);
  const auto bad = io.events(hil::mpc::kHealthMpcBadState);
  ASSERT_EQ(bad.size(), 3u);  // none hidden behind the good one
  std::vector<uint64_t> stamps;
  for (const auto& e : bad) stamps.push_back(e.stamp_ns());
  EXPECT_EQ(stamps, (std::vector<uint64_t>{kPeriodNs, 4 * kPeriodNs, 5 * kPeriodNs}));
  EXPECT_EQ(loop.summary().bad_states, 3u);
  EXPECT_EQ(loop.summary().skipped_states, 4u);
}

TEST_F(MpcLoopTest, AQueueWithoutAValidSampleAnswersItsLastAsRejected) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  answer(loop, io, state(kPeriodNs));
  const std::vector<double> previous = io.commands[0].force_N();
  io.states = {bad_state(3 * kPeriodNs), bad_state(2 * kPeriodNs)};
  loop.poll(io);
  ASSERT_EQ(io.commands.size(), 2u);
  EXPECT_EQ(io.commands[1].stamp_ns(), 2 * kPeriodNs);  // the last to arrive
  EXPECT_EQ(io.commands[1].force_N(), previous);
  EXPECT_TRUE(io.commands[1].plan_force_N().empty());  // a repeated command carries no plan
  EXPECT_EQ(io.commands[1].plan_step_ns(), 0u);
  EXPECT_EQ(io.diagnostics[1].status(), 2);
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcBadState).size(), 2u);
  EXPECT_EQ(loop.last_answered_ns(), kPeriodNs);
}

TEST_F(MpcLoopTest, SkippedStatesAreReportedTheFirstFiveTimesAndEveryHundredth) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  for (uint64_t k = 1; k <= 205; ++k) {
    io.states = {state((2 * k - 1) * kPeriodNs), state(2 * k * kPeriodNs)};
    loop.poll(io);
  }
  EXPECT_EQ(io.commands.size(), 205u);
  EXPECT_EQ(loop.summary().skipped_states, 205u);
  const auto skipped = io.events(hil::mpc::kHealthMpcStatesSkipped);
  ASSERT_EQ(skipped.size(), 7u);  // stalls 1-5, 100 and 200
  EXPECT_EQ(skipped[5].stamp_ns(), 200 * kPeriodNs);
  EXPECT_EQ(skipped[6].stamp_ns(), 400 * kPeriodNs);
}

// --- actuator availability --------------------------------------------------------------------------------

TEST_F(MpcLoopTest, ACylinderFaultyOnActuatorStateLeavesTheProblemAndComesBack) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  std::vector<uint8_t> status(static_cast<std::size_t>(m()), 1);
  std::vector<double> force(static_cast<std::size_t>(m()), 0.0);
  status[1] = hil::dds::kDeviceFaultHold;
  force[1] = 1234.5;
  io.actuator_states.push_back(actuators(status, force));
  answer(loop, io, state(kPeriodNs));
  EXPECT_EQ(loop.in_problem(), (std::vector<bool>{true, false, true, true}));
  const auto out = io.events(hil::mpc::kHealthMpcActuatorExcluded);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].severity(), hil::msg::SEVERITY_WARNING);
  EXPECT_EQ(out[0].actuators(), (std::vector<std::string>{"a1"}));
  EXPECT_NE(out[0].text().find("faulty on actuators/state"), std::string::npos);
  // Effective for the state answered in the same poll: commanded its measured force.
  ASSERT_EQ(io.commands.size(), 1u);
  EXPECT_DOUBLE_EQ(io.commands[0].force_N()[1], 1234.5);

  // A lost heartbeat is faulty too, whatever the device state; a repeated status reports nothing new.
  status[1] = 1 | hil::dds::kStatusNodeLost;
  io.actuator_states.push_back(actuators(status, force));
  answer(loop, io, state(2 * kPeriodNs));
  EXPECT_FALSE(loop.in_problem()[1]);
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcActuatorExcluded).size(), 1u);

  io.actuator_states.push_back(all_active());
  answer(loop, io, state(3 * kPeriodNs));
  EXPECT_EQ(loop.in_problem(), std::vector<bool>(4, true));
  const auto back = io.events(hil::mpc::kHealthMpcActuatorRestored);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].severity(), hil::msg::SEVERITY_INFO);
  EXPECT_EQ(back[0].actuators(), (std::vector<std::string>{"a1"}));
  EXPECT_EQ(back[0].stamp_ns(), 2 * kPeriodNs);  // the newest answered stamp when it was seen
  EXPECT_NE(io.commands[2].force_N()[1], 0.0);   // solved again (the measured force is now 0)
}

TEST_F(MpcLoopTest, HealthEventsNamingACylinderTakeItOutAndBringItBack) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_ERROR, {"a2"}));
  loop.poll(io);
  EXPECT_EQ(loop.in_problem(), (std::vector<bool>{true, true, false, true}));
  const auto out = io.events(hil::mpc::kHealthMpcActuatorExcluded);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NE(out[0].text().find("reported faulty by actuator_gw (health 814)"), std::string::npos) << out[0].text();

  // A warning naming it changes nothing, and neither do the mpc's own events.
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_WARNING, {"a2"}));
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_INFO, {"a2"}, "mpc"));
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_FATAL, {"a0"}, "mpc"));
  loop.poll(io);
  EXPECT_EQ(loop.in_problem(), (std::vector<bool>{true, true, false, true}));
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcActuatorRestored).size(), 0u);

  // An unknown name is reported and ignored; the known one in the same event counts.
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_INFO, {"nope", "a2"}));
  loop.poll(io);
  EXPECT_EQ(loop.in_problem(), std::vector<bool>(4, true));
  ASSERT_EQ(io.events(hil::mpc::kHealthMpcUnknownActuator).size(), 1u);
  EXPECT_NE(io.events(hil::mpc::kHealthMpcUnknownActuator)[0].text().find("'nope'"), std::string::npos);
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcActuatorRestored).size(), 1u);

  // FATAL takes out as ERROR does.
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_FATAL, {"a3"}));
  loop.poll(io);
  EXPECT_FALSE(loop.in_problem()[3]);
}

TEST_F(MpcLoopTest, ACylinderIsBackOnlyWhenItsStatusAndItsHealthEventsAgree) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  std::vector<uint8_t> status(4, 1);
  status[0] = hil::dds::kDeviceFaultDisabled;
  io.actuator_states.push_back(actuators(status, std::vector<double>(4, 0.0)));
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_ERROR, {"a0"}));
  loop.poll(io);
  EXPECT_FALSE(loop.in_problem()[0]);
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_INFO, {"a0"}));  // status still faulty
  loop.poll(io);
  EXPECT_FALSE(loop.in_problem()[0]);
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_ERROR, {"a0"}));
  io.actuator_states.push_back(all_active());  // healthy status, but reported faulty
  loop.poll(io);
  EXPECT_FALSE(loop.in_problem()[0]);
  io.actuator_health.push_back(cylinder_event(hil::msg::SEVERITY_INFO, {"a0"}));
  loop.poll(io);
  EXPECT_TRUE(loop.in_problem()[0]);
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcActuatorExcluded).size(), 1u);
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcActuatorRestored).size(), 1u);
}

// Two gateways (actuator_gw --interface): a0, a1 on one, a2, a3 on the other, each sample carrying its two.
// The entries another gateway carries change nothing; when the second gateway's state stops, only a2 and a3
// leave the problem (kStateStoppedPeriods behind the newest stamp), commanded 0 N; back when carried again.
TEST_F(MpcLoopTest, OnlyTheCylindersOfAGatewayWhoseStateStoppedLeaveTheProblem) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  const auto gateway = [&](uint64_t k, bool first) {
    std::vector<uint8_t> status(4, hil::dds::kStatusNotCarried);
    std::vector<double> force(4, 0.0);
    for (std::size_t i = first ? 0 : 2; i < (first ? 2u : 4u); ++i) {
      status[i] = 1;
      force[i] = 100.0 * static_cast<double>(i + 1);
    }
    auto s = actuators(status, force);
    s.stamp_ns(k * kPeriodNs);
    s.seq(k);
    return s;
  };
  uint64_t k = 1;
  for (; k <= 3; ++k) {
    io.actuator_states.push_back(gateway(k, true));
    io.actuator_states.push_back(gateway(k, false));
    answer(loop, io, state(k * kPeriodNs));
  }
  EXPECT_EQ(loop.in_problem(), std::vector<bool>(4, true)) << "not-carried entries are no fault";
  EXPECT_TRUE(io.events(hil::mpc::kHealthMpcBadActuatorState).empty());
  // The second gateway stops after tick 3: a2, a3 stay in for kStateStoppedPeriods, then leave.
  for (; k <= 3 + hil::mpc::kStateStoppedPeriods; ++k) {
    io.actuator_states.push_back(gateway(k, true));
    answer(loop, io, state(k * kPeriodNs));
    EXPECT_EQ(loop.in_problem(), std::vector<bool>(4, true)) << k;
  }
  io.actuator_states.push_back(gateway(k, true));
  answer(loop, io, state(k * kPeriodNs));
  EXPECT_EQ(loop.in_problem(), (std::vector<bool>{true, true, false, false}));
  const auto out = io.events(hil::mpc::kHealthMpcActuatorExcluded);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].actuators(), (std::vector<std::string>{"a2"}));
  EXPECT_NE(out[0].text().find("without actuators/state since t = 0.03"), std::string::npos) << out[0].text();
  EXPECT_DOUBLE_EQ(io.commands.back().force_N()[2], 0.0) << "excluded: commanded its measured force, 0 N";
  EXPECT_DOUBLE_EQ(io.commands.back().force_N()[3], 0.0);
  // The gateway is back.
  ++k;
  io.actuator_states.push_back(gateway(k, true));
  io.actuator_states.push_back(gateway(k, false));
  answer(loop, io, state(k * kPeriodNs));
  EXPECT_EQ(loop.in_problem(), std::vector<bool>(4, true));
  EXPECT_EQ(io.events(hil::mpc::kHealthMpcActuatorRestored).size(), 2u);
}

TEST_F(MpcLoopTest, AMalformedActuatorStateChangesNothingAndIsReportedOnce) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  std::vector<uint8_t> faulty(4, hil::dds::kDeviceFaultHold);
  io.actuator_states.push_back(actuators({3, 3, 3}, {0, 0, 0}));            // wrong length
  io.actuator_states.push_back(actuators(faulty, {0, 0, std::nan(""), 0}));  // NaN force
  std::vector<uint8_t> reserved(4, 1);
  reserved[2] = 0x10;  // a reserved bit (bit 3, 0x08, is "not carried": another gateway's cylinder)
  io.actuator_states.push_back(actuators(reserved, std::vector<double>(4, 0.0)));
  answer(loop, io, state(kPeriodNs));
  EXPECT_EQ(loop.in_problem(), std::vector<bool>(4, true));
  EXPECT_TRUE(io.events(hil::mpc::kHealthMpcActuatorExcluded).empty());
  const auto bad = io.events(hil::mpc::kHealthMpcBadActuatorState);
  ASSERT_EQ(bad.size(), 1u);
  EXPECT_EQ(bad[0].severity(), hil::msg::SEVERITY_ERROR);
  EXPECT_EQ(loop.summary().bad_actuator_states, 3u);
  ASSERT_EQ(io.commands.size(), 1u);
}

// --- the end of a run ---------------------------------------------------------------------------------------

TEST_F(MpcLoopTest, EndsAfterAnsweringTheStateAtTheDuration) {
  MpcLoopConfig cfg;
  cfg.duration_s = 0.05;
  MpcLoop loop(model(), controller_, cfg);
  FakeIo io;
  Poll p = Poll::kContinue;
  for (uint64_t k = 1; k <= 10 && p == Poll::kContinue; ++k) p = answer(loop, io, state(k * kPeriodNs));
  EXPECT_EQ(p, Poll::kDurationReached);
  EXPECT_EQ(io.commands.back().stamp_ns(), 5 * kPeriodNs);  // t + half a period >= duration
  EXPECT_EQ(io.commands.size(), 5u);
}

TEST_F(MpcLoopTest, IdleExitOnlyAfterAStateWasAnswered) {
  MpcLoopConfig cfg;
  cfg.idle_exit_s = 1.0;
  MpcLoop loop(model(), controller_, cfg);
  FakeIo io;
  io.clock += 10s;
  EXPECT_EQ(loop.poll(io), Poll::kContinue);  // never answered: waits for the loop however long
  answer(loop, io, state(kPeriodNs));
  io.clock += 900ms;
  EXPECT_EQ(loop.poll(io), Poll::kContinue);
  answer(loop, io, state(kPeriodNs));  // a duplicate is not answered, but it is a state: the idle time restarts
  io.clock += 900ms;
  EXPECT_EQ(loop.poll(io), Poll::kContinue);
  io.clock += 200ms;
  EXPECT_EQ(loop.poll(io), Poll::kIdle);
}

TEST_F(MpcLoopTest, RunStopsOnRequestFlushesTheCommandsAndSummarises) {
  MpcLoop loop(model(), controller_, {});
  FakeIo io;
  io.states = {bad_state(kPeriodNs), state(2 * kPeriodNs)};
  io.polls_before_stop = 3;
  const auto s = loop.run(io);
  EXPECT_EQ(io.state_waits, 3);
  EXPECT_EQ(io.command_flushes, 1);
  EXPECT_FALSE(s.model_mismatch);
  EXPECT_EQ(s.commands, 1u);
  EXPECT_EQ(s.bad_states, 1u);
  EXPECT_EQ(s.skipped_states, 1u);
  EXPECT_EQ(s.last_answered_ns, 2 * kPeriodNs);
  EXPECT_GE(s.solve_median_ms, 0.0);
  EXPECT_GE(s.solve_p99_ms, s.solve_median_ms);
  const std::string js = s.to_json();
  EXPECT_EQ(js.rfind("{\"commands\":1,\"solve_median_ms\":", 0), 0u) << js;
  EXPECT_NE(js.find(",\"overruns\":0,\"bad_states\":1,\"skipped_states\":1,\"bad_actuator_states\":0}"),
            std::string::npos)
      << js;
}

TEST_F(MpcLoopTest, RefusesAModelWithoutOneActuatorNamePerInput) {
  auto f = make_frame();
  f.model.actuators.pop_back();
  EXPECT_THROW({ MpcLoop loop(f.model, controller_, {}); }, std::invalid_argument);
}

}  // namespace
