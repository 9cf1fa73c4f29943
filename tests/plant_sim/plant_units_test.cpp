// Library-level tests of plant_sim without DDS: force checks, bad inputs never applied, sensor noise and
// faults, wind CSV and gust loads with their external work, the lockstep loop's protocol and determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <functional>
#include <fstream>
#include <limits>
#include <thread>
#include <tuple>

#include "plant_sim/force_input.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/loads.hpp"
#include "plant_sim/model_identity.hpp"
#include "plant_sim/plant_loop.hpp"
#include "plant_sim/sensors.hpp"
#include "tests/plant_sim/test_models.hpp"

namespace {
namespace t = hil::plant::test;
using hil::plant::ForceInput;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(ForceCheck, RejectsWrongLengthNaNInfinityAndOutOfLimit) {
  const Eigen::VectorXd limits = Eigen::VectorXd::Constant(3, 100.0);
  EXPECT_FALSE(hil::plant::check_forces({1.0, -100.0, 100.0}, limits));
  EXPECT_TRUE(hil::plant::check_forces({1.0, 2.0}, limits));
  EXPECT_TRUE(hil::plant::check_forces({1.0, 2.0, 3.0, 4.0}, limits));
  EXPECT_TRUE(hil::plant::check_forces({1.0, kNaN, 3.0}, limits));
  EXPECT_TRUE(hil::plant::check_forces({1.0, std::numeric_limits<double>::infinity(), 3.0}, limits));
  const auto e = hil::plant::check_forces({1.0, 2.0, -100.5}, limits);
  ASSERT_TRUE(e);
  EXPECT_NE(e->find("force_N[2]"), std::string::npos) << *e;
  EXPECT_FALSE(hil::plant::check_forces({1.0, 2.0, -100.5}, limits, 0.01));
}

// A scripted peer: answers tick k with script(k) (or nothing), records everything the plant publishes.
class ScriptedIo final : public hil::plant::PlantIo {
 public:
  std::function<std::vector<ForceInput>(uint64_t stamp_ns)> script;
  uint64_t period_ns = 0;
  std::vector<hil::msg::SensorFrame> frames;
  std::vector<hil::msg::PlantTruth> truths;
  std::vector<hil::msg::HealthEvent> health;
  std::deque<ForceInput> queue;
  std::deque<hil::msg::FaultCommand> faults;
  // The answer of tick 0 comes only after the plant has waited this long for it (peers still starting).
  std::chrono::nanoseconds first_answer_delay{0};
  std::chrono::nanoseconds waited_for_first{0};
  // Called for every frame published (script: only for a tick's first frame).
  std::function<std::vector<ForceInput>(uint64_t stamp_ns)> frame_script;
  void publish_sensors(const hil::msg::SensorFrame& f) override {
    frames.push_back(f);
    if (f.stamp_ns() % period_ns == 0 && script)
      for (auto& in : script(f.stamp_ns())) queue.push_back(in);
    if (frame_script)
      for (auto& in : frame_script(f.stamp_ns())) queue.push_back(in);
  }
  void publish_truth(const hil::msg::PlantTruth& x) override { truths.push_back(x); }
  void publish_health(const hil::msg::HealthEvent& e) override { health.push_back(e); }
  bool next_force_input(ForceInput& in, std::chrono::nanoseconds timeout) override {
    if (queue.empty()) {
      std::this_thread::sleep_for(std::min(timeout, std::chrono::nanoseconds(std::chrono::milliseconds(1))));
      return false;
    }
    if (truths.size() <= 1 && waited_for_first < first_answer_delay) {  // still at tick 0
      const auto wait = std::min(timeout, first_answer_delay - waited_for_first);
      std::this_thread::sleep_for(wait);
      waited_for_first += wait;
      return false;
    }
    in = queue.front();
    queue.pop_front();
    return true;
  }
  // The stop port: asked at every tick and while a tick waits (nullptr: never).
  std::function<bool()> stop;
  bool stop_requested() override { return stop && stop(); }
  // The command-seen port (CAN mode's start handshake; nullptr: never).
  std::function<bool()> seen;
  bool command_seen() override { return seen && seen(); }
  bool next_fault(hil::msg::FaultCommand& c) override {
    if (faults.empty()) return false;
    c = faults.front();
    faults.pop_front();
    return true;
  }
  int count(uint32_t code) const {
    int n = 0;
    for (auto& e : health) n += e.code() == code;
    return n;
  }
};

ForceInput input(uint64_t stamp, std::vector<double> f) {
  ForceInput in;
  in.stamp_ns = stamp;
  in.force_N = std::move(f);
  return in;
}

hil::plant::PlantConfig fast_config() {
  hil::plant::PlantConfig c;
  c.control_rate_hz = 100.0;
  c.sensor_rate_hz = 500.0;
  c.duration_s = 0.2;
  c.lockstep_timeout_s = 0.05;
  c.resend_interval_s = 0.02;
  return c;
}

// fast_config in real time with the start handshake (RealtimeStart::kFirstInput), for the real-time start tests.
hil::plant::PlantConfig realtime_config(double duration_s, double first_tick_timeout_s) {
  auto c = fast_config();
  c.mode = hil::plant::TimeMode::kRealTime;
  c.duration_s = duration_s;
  c.first_tick_timeout_s = first_tick_timeout_s;
  c.realtime_start = hil::plant::RealtimeStart::kFirstInput;
  return c;
}

// A gateway's state that carries no command yet (its cylinders in HOLD): it does not start the clock.
ForceInput hold_input(uint64_t stamp) {
  ForceInput in = input(stamp, {0.0, 0.0});
  in.carries_command = false;
  return in;
}

// The 4-DOF chain's plant loop with its integrator, seeded sensors and a ScriptedIo on the loop's period.
struct ChainLoop {
  explicit ChainLoop(const hil::plant::PlantConfig& config) : loop(model, integrator, sensors, config) {
    io.period_ns = loop.control_period_ns();
  }
  const hil::model::PhModel model = t::chain_model(4, 2);
  hil::plant::PlantIntegrator integrator{model};
  hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, 7);
  hil::plant::PlantLoop loop;
  ScriptedIo io;
};

TEST(PlantLoop, BadCommandsAreRejectedWithHealthEventsAndNeverApplied) {
  const auto model = t::chain_model(4, 2);
  hil::plant::PlantIntegrator integrator(model, t::chain_forced_options());
  auto sensors = hil::plant::SensorModel::from_model(model, 7);
  hil::plant::PlantLoop loop(model, integrator, sensors, fast_config());
  ScriptedIo io;
  io.period_ns = loop.control_period_ns();
  const uint64_t p = io.period_ns;
  // Tick 0: a valid command. Ticks 1..3: NaN, wrong length, above the limit. Tick 4: a valid one again.
  io.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
    const uint64_t k = stamp / p;
    if (k == 1) return {input(stamp, {kNaN, 1.0})};
    if (k == 2) return {input(stamp, {1.0, 1.0, 1.0})};
    if (k == 3) return {input(stamp, {1.0, 5000.0})};
    if (k == 4) return {input(stamp, {-200.0, 300.0})};
    return {input(stamp, {500.0, -400.0})};
  };
  const auto summary = loop.run(io);
  EXPECT_EQ(summary.forces_rejected, 3u);
  EXPECT_EQ(io.count(hil::plant::kHealthForceRejected), 3);
  EXPECT_EQ(summary.lockstep_timeouts, 0u);
  EXPECT_EQ(summary.ticks, loop.n_ticks() + 1);

  // The same run with the bad ticks answered by the previous forces must give the same trajectory:
  // the rejected vectors were never applied, not even partly or clipped.
  hil::plant::PlantIntegrator integrator2(model, t::chain_forced_options());
  auto sensors2 = hil::plant::SensorModel::from_model(model, 7);
  hil::plant::PlantLoop loop2(model, integrator2, sensors2, fast_config());
  ScriptedIo io2;
  io2.period_ns = p;
  io2.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
    const uint64_t k = stamp / p;
    if (k == 4) return {input(stamp, {-200.0, 300.0})};
    return {input(stamp, {500.0, -400.0})};
  };
  loop2.run(io2);
  ASSERT_EQ(io.truths.size(), io2.truths.size());
  for (size_t i = 0; i < io.truths.size(); ++i) EXPECT_EQ(io.truths[i].x(), io2.truths[i].x()) << "tick " << i;
  EXPECT_LT(std::abs(summary.energy_residual_J), 1e-6 * summary.initial_J);
}

TEST(PlantLoop, LockstepProtocolIgnoresDuplicatesAndTimesOutWithoutDeadlock) {
  const auto model = t::chain_model(4, 2);
  hil::plant::PlantIntegrator integrator(model);
  auto sensors = hil::plant::SensorModel::from_model(model, 7);
  const auto config = fast_config();
  hil::plant::PlantLoop loop(model, integrator, sensors, config);
  ScriptedIo io;
  io.period_ns = loop.control_period_ns();
  const uint64_t p = io.period_ns;
  // Every answer is sent twice (a DDS retransmission or a duplicated peer), plus a stale one; tick 5 gets none.
  io.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
    if (stamp / p == 5) return {};
    std::vector<ForceInput> out = {input(stamp, {10.0, 20.0}), input(stamp, {10.0, 20.0})};
    if (stamp >= p) out.push_back(input(stamp - p, {999.0, 999.0}));
    return out;
  };
  const auto s = loop.run(io);
  EXPECT_EQ(s.lockstep_timeouts, 1u);
  EXPECT_EQ(io.count(hil::plant::kHealthLockstepTimeout), 1);
  EXPECT_GE(s.frames_resent, 1u);  // the frame of tick 5 was re-sent while waiting
  EXPECT_EQ(s.forces_accepted, loop.n_ticks() - 1);
  // Truth: one per tick, seq 0..N, stamps k period, lateness 0 in lockstep.
  ASSERT_EQ(io.truths.size(), loop.n_ticks() + 1);
  for (size_t k = 0; k < io.truths.size(); ++k) {
    EXPECT_EQ(io.truths[k].seq(), k);
    EXPECT_EQ(io.truths[k].stamp_ns(), k * p);
    EXPECT_EQ(io.truths[k].lateness_s(), 0.0);
  }
  // Frames: seq j at j * sensor period, each seq once apart from re-sends of the same frame.
  std::map<uint64_t, hil::msg::SensorFrame> by_seq;
  for (const auto& f : io.frames) {
    auto [it, fresh] = by_seq.emplace(f.seq(), f);
    if (!fresh) {
      EXPECT_EQ(it->second.values(), f.values()) << "a re-sent frame must be identical";
    }
    EXPECT_EQ(f.stamp_ns(), f.seq() * loop.sensor_period_ns());
  }
  EXPECT_EQ(by_seq.size(), loop.n_ticks() * loop.frames_per_tick() + 1);
}

// Tick 0's answer includes the peers' start-up: it may take up to first_tick_timeout_s (plant_sim: its
// --startup-timeout-s) without a lockstep timeout; without that allowance the same delay is one.
TEST(PlantLoop, TickZeroWaitsForThePeersStartUp) {
  const auto model = t::chain_model(4, 2);
  for (const double first_tick_timeout_s : {0.0, 2.0}) {
    auto config = fast_config();  // lockstep timeout 0.05 s
    config.first_tick_timeout_s = first_tick_timeout_s;
    hil::plant::PlantIntegrator integrator(model);
    auto sensors = hil::plant::SensorModel::from_model(model, 7);
    hil::plant::PlantLoop loop(model, integrator, sensors, config);
    ScriptedIo io;
    io.period_ns = loop.control_period_ns();
    io.first_answer_delay = std::chrono::milliseconds(200);
    io.script = [&](uint64_t stamp) -> std::vector<ForceInput> { return {input(stamp, {10.0, 20.0})}; };
    const auto s = loop.run(io);
    EXPECT_EQ(s.lockstep_timeouts, first_tick_timeout_s > 0 ? 0u : 1u) << first_tick_timeout_s;
    EXPECT_EQ(io.count(hil::plant::kHealthLockstepTimeout), first_tick_timeout_s > 0 ? 0 : 1);
    EXPECT_EQ(s.forces_accepted, first_tick_timeout_s > 0 ? loop.n_ticks() : loop.n_ticks() - 1);
  }
}

// Real time, the start handshake: tick 0 goes out once, frame 0 is re-sent while the controller sets up, inputs
// that carry no command (a gateway's HOLD states) do not start the clock, and the first one that does acts over
// tick 0. Without the handshake (kImmediate) the clock runs on and tick 0 goes without forces. No timing bound:
// only counts that a loaded machine cannot change.
TEST(PlantLoop, RealTimeStartHandshakeWaitsForTheFirstInputCarryingACommand) {
  for (const auto start : {hil::plant::RealtimeStart::kFirstInput, hil::plant::RealtimeStart::kImmediate}) {
    const bool handshake = start == hil::plant::RealtimeStart::kFirstInput;
    auto config = realtime_config(0.05, 5.0);
    config.realtime_start = start;
    ChainLoop c(config);
    auto& loop = c.loop;
    auto& io = c.io;
    io.first_answer_delay = std::chrono::milliseconds(100);
    bool first = true;
    io.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
      if (stamp != 0) return {};
      std::vector<ForceInput> out;
      if (first) {  // the gateway's state before any command: all cylinders in HOLD
        out.push_back(hold_input(0));
        first = false;
      }
      out.push_back(input(0, {10.0, 20.0}));
      return out;
    };
    const auto s = loop.run(io);
    ASSERT_EQ(io.truths.size(), loop.n_ticks() + 1) << handshake;
    for (size_t k = 0; k < io.truths.size(); ++k) EXPECT_EQ(io.truths[k].seq(), k) << "each tick's truth once";
    EXPECT_EQ(io.count(hil::plant::kHealthStartupTimeout), 0);
    // truths[1] is the state after tick 0: supplied energy there means forces acted over tick 0.
    if (handshake) {
      EXPECT_GE(s.frames_resent, 1u) << "frame 0 re-sent while the answer was delayed";
      EXPECT_EQ(s.forces_accepted, 1u) << "the first answer, and only it (not the HOLD state)";
      EXPECT_NE(io.truths[1].supplied_J(), 0.0) << "the first answer acts over tick 0";
    } else {
      EXPECT_EQ(s.frames_resent, 0u);
      EXPECT_EQ(io.truths[1].supplied_J(), 0.0) << "the clock ran on while the controller set up";
    }
  }
}

// CAN mode: the force input (actuators/state) carries no command yet, but a command seen beside it starts the
// clock (the gateway may not have the first command, or its cylinders may not be ACTIVE yet).
TEST(PlantLoop, RealTimeStartHandshakeEndsOnACommandSeenBesideTheForceInput) {
  ChainLoop c(realtime_config(0.03, 5.0));
  auto& loop = c.loop;
  auto& io = c.io;
  const auto begin = std::chrono::steady_clock::now();
  io.seen = [&] { return std::chrono::steady_clock::now() - begin > std::chrono::milliseconds(100); };
  io.script = [&](uint64_t stamp) -> std::vector<ForceInput> { return {hold_input(stamp)}; };
  const auto s = loop.run(io);
  EXPECT_EQ(io.count(hil::plant::kHealthStartupTimeout), 0) << "the command seen ended the wait, not the timeout";
  EXPECT_GE(s.frames_resent, 1u);
  EXPECT_EQ(io.truths.size(), loop.n_ticks() + 1);
}

// A command seen while no force input has come (the gateway's writer does not send to the plant yet) does not
// start the clock: the run waits for the force path, here until the timeout.
TEST(PlantLoop, RealTimeStartHandshakeWaitsForTheForcePathToo) {
  ChainLoop c(realtime_config(0.03, 0.3));
  auto& loop = c.loop;
  auto& io = c.io;
  io.seen = [] { return true; };
  loop.run(io);
  EXPECT_EQ(io.count(hil::plant::kHealthStartupTimeout), 1) << "no force input: the clock waited for the timeout";
}

// --force-update: an answer that arrives two frames into a tick acts from the next frame (kFrame) or from the
// next tick (kTick). Counts and the energy account only, no timing bound.
TEST(PlantLoop, RealTimeForceUpdateAtTheFrameOrAtTheTick) {
  for (const auto update : {hil::plant::ForceUpdate::kFrame, hil::plant::ForceUpdate::kTick}) {
    const bool frame = update == hil::plant::ForceUpdate::kFrame;
    auto config = fast_config();  // 100 Hz ticks, 500 Hz frames: 5 frames a tick
    config.mode = hil::plant::TimeMode::kRealTime;
    config.duration_s = 0.05;
    config.force_update = update;
    ChainLoop c(config);
    auto& loop = c.loop;
    auto& io = c.io;
    const uint64_t frame_ns = io.period_ns / 5;
    io.frame_script = [&](uint64_t stamp) -> std::vector<ForceInput> {
      if (stamp % io.period_ns != 2 * frame_ns) return {};
      return {input(stamp - 2 * frame_ns, {10.0, 20.0})};  // the answer of the tick, two frames late
    };
    const auto s = loop.run(io);
    ASSERT_EQ(io.truths.size(), loop.n_ticks() + 1);
    if (frame) {
      EXPECT_EQ(s.forces_within_tick, loop.n_ticks()) << "each tick's answer acted within its tick";
      EXPECT_NE(io.truths[1].supplied_J(), 0.0) << "the answer of tick 0 acted before tick 1";
    } else {
      EXPECT_EQ(s.forces_within_tick, 0u);
      EXPECT_EQ(io.truths[1].supplied_J(), 0.0) << "the answer of tick 0 acts from tick 1";
      EXPECT_NE(io.truths[2].supplied_J(), 0.0);
    }
    EXPECT_EQ(s.forces_accepted, loop.n_ticks() - (frame ? 0 : 1));
  }
}

// CAN mode: frame 0 goes out only once a force input has come (the gateway's HOLD state, queued here before
// frame 0); then the first state carrying a command starts the clock. Without any force input the start-up
// times out with one warning and the run goes on.
TEST(PlantLoop, RealTimeStartInCanModeWaitsForTheForcePathBeforeFrameZero) {
  for (const bool force_path : {true, false}) {
    auto config = realtime_config(0.03, force_path ? 5.0 : 0.2);
    config.actuators = hil::plant::ActuatorSource::kCan;
    ChainLoop c(config);
    auto& loop = c.loop;
    auto& io = c.io;
    if (force_path) {
      io.queue.push_back(hold_input(0));
      io.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
        return {input(stamp, {10.0, 20.0})};  // ACTIVE: carries the command
      };
    }
    const auto s = loop.run(io);
    ASSERT_EQ(io.truths.size(), loop.n_ticks() + 1) << force_path;
    if (force_path) {
      EXPECT_EQ(io.count(hil::plant::kHealthStartupTimeout), 0);
      EXPECT_NE(io.truths[1].supplied_J(), 0.0) << "the first ACTIVE state acted over tick 0";
    } else {
      EXPECT_EQ(io.count(hil::plant::kHealthStartupTimeout), 1) << "one warning for the start-up";
      EXPECT_EQ(s.forces_accepted, 0u);
    }
  }
}

TEST(PlantLoop, RealTimeStartHandshakeTimesOutWithAWarningAndRunsOn) {
  ChainLoop c(realtime_config(0.03, 0.05));
  auto& loop = c.loop;
  auto& io = c.io;
  const auto s = loop.run(io);  // nobody answers
  EXPECT_EQ(io.count(hil::plant::kHealthStartupTimeout), 1);
  EXPECT_EQ(io.truths.size(), loop.n_ticks() + 1);
  EXPECT_EQ(s.forces_accepted, 0u);
}

TEST(PlantLoop, AnExpiredCommandGoesToZeroForcesWithEventsAndFreshOnesApplyAgain) {
  // Commands valid for two periods (as the mpc sends them); ticks 5..9 get none (a frozen mpc). Tick 5 and 6
  // still hold the command of tick 4 (valid until t_6); at tick 7 it has expired: one 5009 event and zero
  // forces through tick 9; tick 10's command applies again with a 5010 event.
  const auto model = t::chain_model(4, 2);
  auto config = fast_config();
  config.lockstep_timeout_s = 0.01;
  hil::plant::PlantIntegrator integrator(model, t::chain_forced_options());
  auto sensors = hil::plant::SensorModel::from_model(model, 7);
  hil::plant::PlantLoop loop(model, integrator, sensors, config);
  ScriptedIo io;
  io.period_ns = loop.control_period_ns();
  const uint64_t p = io.period_ns;
  const std::vector<double> f = {300.0, -250.0};
  io.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
    const uint64_t k = stamp / p;
    if (k >= 5 && k <= 9) return {};
    ForceInput in = input(stamp, f);
    in.valid_until_ns = stamp + 2 * p;
    return {in};
  };
  const auto s = loop.run(io);
  EXPECT_EQ(s.lockstep_timeouts, 5u);
  EXPECT_EQ(s.commands_expired, 1u);
  ASSERT_EQ(io.count(hil::plant::kHealthCommandExpired), 1);
  ASSERT_EQ(io.count(hil::plant::kHealthCommandResumed), 1);
  for (const auto& e : io.health) {
    if (e.code() == hil::plant::kHealthCommandExpired) {
      EXPECT_EQ(e.stamp_ns(), 7 * p);
      EXPECT_EQ(e.severity(), hil::msg::SEVERITY_ERROR);
    }
    if (e.code() == hil::plant::kHealthCommandResumed) {
      EXPECT_EQ(e.stamp_ns(), 10 * p);
    }
  }

  // The same trajectory as a peer that answers ticks 5, 6 with the old forces and 7..9 with zero ones.
  hil::plant::PlantIntegrator integrator2(model, t::chain_forced_options());
  auto sensors2 = hil::plant::SensorModel::from_model(model, 7);
  hil::plant::PlantLoop loop2(model, integrator2, sensors2, config);
  ScriptedIo io2;
  io2.period_ns = p;
  io2.script = [&](uint64_t stamp) -> std::vector<ForceInput> {
    const uint64_t k = stamp / p;
    return {input(stamp, k >= 7 && k <= 9 ? std::vector<double>{0.0, 0.0} : f)};
  };
  const auto s2 = loop2.run(io2);
  EXPECT_EQ(s2.commands_expired, 0u);
  ASSERT_EQ(io.truths.size(), io2.truths.size());
  for (size_t i = 0; i < io.truths.size(); ++i) EXPECT_EQ(io.truths[i].x(), io2.truths[i].x()) << "tick " << i;
}

// A stop (plant_sim: SIGINT, SIGTERM) ends the run at the tick it comes in, with the summary of the ticks run:
// after a tick's truth, and also while a lockstep tick waits for forces that do not come (no timeout event,
// no waiting out the lockstep timeout). What was published before is what an unstopped run publishes.
TEST(PlantLoop, AStopEndsTheRunAtItsTickWithTheSummaryOfTheTicksRun) {
  const auto model = t::chain_model(4, 2);
  auto make_run = [&](const std::function<void(ScriptedIo&)>& setup, hil::plant::PlantConfig config) {
    hil::plant::PlantIntegrator integrator(model, t::chain_forced_options());
    auto sensors = hil::plant::SensorModel::from_model(model, 7);
    hil::plant::PlantLoop loop(model, integrator, sensors, config);
    auto io = std::make_unique<ScriptedIo>();
    io->period_ns = loop.control_period_ns();
    const uint64_t p = io->period_ns;
    io->script = [p](uint64_t stamp) -> std::vector<ForceInput> {
      if (stamp / p == 5) return {};  // tick 5 gets no answer
      return {input(stamp, {100.0 * static_cast<double>(stamp / p), -50.0})};
    };
    setup(*io);
    const auto t0 = std::chrono::steady_clock::now();
    const auto summary = loop.run(*io);
    return std::make_tuple(summary, std::move(io), std::chrono::steady_clock::now() - t0);
  };
  auto config = fast_config();  // 20 ticks
  const uint64_t p = 10'000'000;

  // Unstopped: tick 5 times out once.
  const auto [full, full_io, full_wall] = make_run([](ScriptedIo&) {}, config);
  ASSERT_FALSE(full.stopped);
  EXPECT_EQ(full.lockstep_timeouts, 1u);
  EXPECT_EQ(full.ticks, 21u);
  EXPECT_NE(full.to_json().find("\"stopped\":false"), std::string::npos) << full.to_json();

  // Stopped after tick 3's truth: 4 ticks, 3 periods simulated, the same truths as the full run's first 4.
  const auto [early, early_io, early_wall] =
      make_run([](ScriptedIo& io) { io.stop = [&io] { return io.truths.size() >= 4; }; }, config);
  EXPECT_TRUE(early.stopped);
  EXPECT_EQ(early.ticks, 4u);
  EXPECT_EQ(early.end_stamp_ns, 3 * p);
  EXPECT_DOUBLE_EQ(early.simulated_s, 0.03);
  EXPECT_EQ(early.forces_accepted, 3u);
  EXPECT_EQ(early.lockstep_timeouts, 0u);
  ASSERT_EQ(early_io->truths.size(), 4u);
  for (size_t k = 0; k < early_io->truths.size(); ++k) EXPECT_EQ(early_io->truths[k].x(), full_io->truths[k].x()) << k;
  EXPECT_EQ(early.final_J, early_io->truths.back().hamiltonian_J());
  EXPECT_EQ(early.supplied_J, early_io->truths.back().supplied_J());
  EXPECT_NE(early.to_json().find("\"stopped\":true"), std::string::npos) << early.to_json();

  // Stopped while tick 5 waits for forces, with a lockstep timeout of 10 s: the run ends at tick 5 at once.
  config.lockstep_timeout_s = 10.0;
  const auto [waiting, waiting_io, waiting_wall] = make_run(
      [](ScriptedIo& io) {
        // Tick 5's truth is out: the first ask is the tick's own, the next ones come during its wait.
        io.stop = [&io, asked_at_5 = 0]() mutable { return io.truths.size() == 6 && ++asked_at_5 > 3; };
      },
      config);
  EXPECT_TRUE(waiting.stopped);
  EXPECT_EQ(waiting.ticks, 6u);
  EXPECT_EQ(waiting.end_stamp_ns, 5 * p);
  EXPECT_EQ(waiting.lockstep_timeouts, 0u);
  EXPECT_EQ(waiting_io->count(hil::plant::kHealthLockstepTimeout), 0);
  EXPECT_EQ(waiting.forces_accepted, 5u);
  EXPECT_LT(std::chrono::duration<double>(waiting_wall).count(), 2.0) << "the wait did not end on the stop";
}

TEST(PlantLoop, SameSeedSameTruthDifferentSeedDifferentNoise) {
  const auto model = t::chain_model(4, 2);
  auto run = [&](uint64_t seed) {
    hil::plant::PlantIntegrator integrator(model);
    auto sensors = hil::plant::SensorModel::from_model(model, seed);
    auto config = fast_config();
    config.seed = seed;
    hil::plant::PlantLoop loop(model, integrator, sensors, config);
    auto io = std::make_unique<ScriptedIo>();
    io->period_ns = loop.control_period_ns();
    ScriptedIo* raw = io.get();
    io->script = [raw](uint64_t stamp) -> std::vector<ForceInput> {
      const auto& v = raw->frames.back().values();  // feedback on the noisy tip reading
      return {input(stamp, {std::clamp(-1e5 * v[0], -1000.0, 1000.0), 0.0})};
    };
    loop.run(*io);
    return io;
  };
  const auto a = run(11), b = run(11), c = run(12);
  ASSERT_EQ(a->truths.size(), b->truths.size());
  for (size_t i = 0; i < a->truths.size(); ++i) {
    EXPECT_EQ(a->truths[i].x(), b->truths[i].x());
    EXPECT_EQ(a->truths[i].hamiltonian_J(), b->truths[i].hamiltonian_J());
    EXPECT_EQ(a->truths[i].supplied_J(), b->truths[i].supplied_J());
  }
  EXPECT_NE(a->frames[3].values(), c->frames[3].values());
}

TEST(Sensors, NoiseIsSeededAndHasTheGivenStandardDeviation) {
  hil::plant::SensorModel a({"s0", "s1"}, Eigen::Vector2d(0.0, 0.5), 3), b({"s0", "s1"}, Eigen::Vector2d(0.0, 0.5), 3);
  std::vector<double> va, vb;
  std::vector<bool> ok;
  double sum2 = 0.0;
  constexpr int kSamples = 20000;
  for (int i = 0; i < kSamples; ++i) {
    a.sample(i * 1e-3, Eigen::Vector2d(1.0, 2.0), va, ok);
    b.sample(i * 1e-3, Eigen::Vector2d(1.0, 2.0), vb, ok);
    ASSERT_EQ(va, vb);
    EXPECT_EQ(va[0], 1.0);
    sum2 += (va[1] - 2.0) * (va[1] - 2.0);
  }
  EXPECT_NEAR(std::sqrt(sum2 / kSamples), 0.5, 0.02);
}

hil::msg::FaultCommand fault(std::string target, std::string kind, std::vector<double> p, double duration_s = 0,
                             double begin_s = 0) {
  hil::msg::FaultCommand c;
  c.target(std::move(target));
  c.kind(std::move(kind));
  c.parameters(std::move(p));
  c.duration_s(duration_s);
  c.stamp_ns(static_cast<uint64_t>(begin_s * 1e9));
  return c;
}

TEST(Sensors, FaultsBiasDropoutSpikeStuckAndClear) {
  hil::plant::SensorModel s({"a", "b", "c"}, Eigen::Vector3d::Zero(), 1);
  const Eigen::Vector3d clean(1.0, 2.0, 3.0);
  std::vector<double> v;
  std::vector<bool> ok;
  EXPECT_FALSE(s.apply(fault("plant_sim:a", "sensor_bias", {0.25}, 0.1, 0.0), 0.0));
  EXPECT_FALSE(s.apply(fault("plant_sim:#1", "sensor_dropout", {}), 0.0));
  EXPECT_FALSE(s.apply(fault("plant_sim:c", "sensor_spike", {10.0, 1.0}, 0.0, 0.05), 0.0));  // begins at 0.05 s
  s.sample(0.0, clean, v, ok);
  EXPECT_EQ(v[0], 1.25);
  EXPECT_FALSE(ok[1]);
  EXPECT_TRUE(std::isnan(v[1]));
  EXPECT_EQ(v[2], 3.0);
  s.sample(0.06, clean, v, ok);
  EXPECT_EQ(std::abs(v[2] - 3.0), 10.0);
  s.sample(0.2, clean, v, ok);  // the bias lasted 0.1 s
  EXPECT_EQ(v[0], 1.0);
  EXPECT_FALSE(s.apply(fault("plant_sim", "clear", {}), 0.2));
  s.sample(0.3, clean, v, ok);
  EXPECT_TRUE(ok[1]);
  EXPECT_EQ(v, std::vector<double>({1.0, 2.0, 3.0}));
  EXPECT_FALSE(s.apply(fault("plant_sim:b", "sensor_stuck", {}), 0.3));
  s.sample(0.31, clean, v, ok);
  s.sample(0.32, Eigen::Vector3d(1.0, 7.0, 3.0), v, ok);
  EXPECT_EQ(v[1], 2.0);
  // Not for us, and bad ones.
  bool applied = true;
  EXPECT_FALSE(s.apply(fault("estimator", "sensor_bias", {1.0}), 0.0, &applied));
  EXPECT_FALSE(applied);
  EXPECT_TRUE(s.apply(fault("plant_sim:zz", "sensor_bias", {1.0}), 0.0));
  EXPECT_TRUE(s.apply(fault("plant_sim:a", "sensor_bias", {}), 0.0));
  EXPECT_TRUE(s.apply(fault("plant_sim:a", "sensor_melt", {}), 0.0));
  EXPECT_TRUE(s.apply(fault("plant_sim:a", "sensor_spike", {1.0, 2.0}), 0.0));
  EXPECT_TRUE(s.apply(fault("plant_sim:a", "sensor_bias", {kNaN}), 0.0));
  EXPECT_TRUE(s.apply(fault("plant_sim:a", "clear", {1.0}), 0.0));
}

// A launcher sends faults ahead, stamped with their start: the result must not depend on when they arrive.
TEST(Sensors, ScheduledFaultsAndClearTakeEffectAtTheirStamp) {
  hil::plant::SensorModel s({"a", "b"}, Eigen::Vector2d::Zero(), 1);
  const Eigen::Vector2d clean(1.0, 2.0);
  std::vector<double> v;
  std::vector<bool> ok;
  EXPECT_FALSE(s.apply(fault("plant_sim:a", "sensor_bias", {0.5}, 0.0, 0.1), 0.0));      // from 0.1 s, until cleared
  EXPECT_FALSE(s.apply(fault("plant_sim:*", "sensor_dropout", {}, 0.05, 0.3), 0.0));    // 0.3 .. 0.35 s
  EXPECT_FALSE(s.apply(fault("plant_sim", "clear", {}, 0.0, 0.2), 0.0));                // at 0.2 s
  s.sample(0.05, clean, v, ok);
  EXPECT_EQ(v[0], 1.0);
  s.sample(0.15, clean, v, ok);
  EXPECT_EQ(v[0], 1.5);
  s.sample(0.2, clean, v, ok);  // the clear ends the bias at its stamp ...
  EXPECT_EQ(v[0], 1.0);
  s.sample(0.3, clean, v, ok);  // ... and drops the dropout that would have begun after it
  EXPECT_TRUE(ok[0] && ok[1]);
  // A fault stamped at a frame's time (ns, as plant_loop stamps frames: 300000000 ns is 0.3 s, not
  // 300000000 * 1e-9 = 0.30000000000000004) covers that frame.
  EXPECT_FALSE(s.apply(fault("plant_sim:a", "sensor_dropout", {}, 0.01, 0.3), 0.0));
  s.sample(300'000'000 / 1e9, clean, v, ok);
  EXPECT_FALSE(ok[0]);
  EXPECT_FALSE(s.apply(fault("plant_sim:b", "sensor_dropout", {}, 0.05, 0.4), 0.32));
  s.sample(0.39, clean, v, ok);
  EXPECT_TRUE(ok[1]);
  s.sample(0.4, clean, v, ok);
  EXPECT_FALSE(ok[1]);
  s.sample(0.45, clean, v, ok);
  EXPECT_TRUE(ok[1]);
}

TEST(Loads, WindCsvIsInterpolatedAndItsWorkEntersTheEnergyAccount) {
  auto model = t::chain_model(4, 2);
  for (int i = 0; i < 4; ++i) {
    model.dofs.push_back({i, 0});
    model.nodes.push_back(Eigen::Vector3d(i, 0, 0));
  }
  const std::string path = "/tmp/plant_wind_" + std::to_string(::getpid()) + ".csv";
  {
    std::ofstream f(path);
    f << "# test wind\ntime_s,4:ux,2:ux\n0.0,0,0\n0.1,1000,-500\n0.3,0,200\n";
  }
  auto wind = std::make_shared<hil::plant::WindCsvLoad>(model, path);
  Eigen::VectorXd s(2);
  wind->signals(0.05, s);
  EXPECT_DOUBLE_EQ(s[0], 500.0);
  EXPECT_DOUBLE_EQ(s[1], -250.0);
  wind->signals(1.0, s);
  EXPECT_DOUBLE_EQ(s[0], 0.0);
  EXPECT_EQ(wind->pattern()(3, 0), 1.0);
  hil::plant::PlantIntegrator integrator(model, {}, {wind});
  integrator.advance_to(0.5);
  EXPECT_NE(integrator.external_J(), 0.0);
  EXPECT_LT(std::abs(integrator.energy_residual_J()), 1e-6 * integrator.initial_hamiltonian_J());
  {
    std::ofstream f(path);
    f << "time_s,9:ux\n0,1\n";
  }
  EXPECT_THROW(hil::plant::WindCsvLoad(model, path), std::runtime_error);
  {
    std::ofstream f(path);
    f << "time_s,1:ux\n0,1\n0,2\n";
  }
  EXPECT_THROW(hil::plant::WindCsvLoad(model, path), std::runtime_error);
  std::remove(path.c_str());
}

TEST(Loads, GustFollowsTheKaimalVarianceAndIsSeeded) {
  auto model = t::chain_model(4, 2);
  for (int i = 0; i < 4; ++i) {
    model.dofs.push_back({i, 0});
    model.nodes.push_back(Eigen::Vector3d(i, 0, 0));
  }
  hil::plant::GustOptions o;
  o.nodes = {3, 4};
  o.n_components = 400;
  o.max_frequency_hz = 20.0;
  o.seed = 5;
  const hil::plant::GustLoad g1(model, o), g2(model, o);
  o.seed = 6;
  const hil::plant::GustLoad g3(model, o);
  EXPECT_EQ(g1.velocity_fluctuation_mps(1.234), g2.velocity_fluctuation_mps(1.234));
  EXPECT_NE(g1.velocity_fluctuation_mps(1.234), g3.velocity_fluctuation_mps(1.234));
  // Sample variance over a long record against the integral of the spectrum up to f_max.
  double var = 0.0, expected = 0.0;
  constexpr int kSamples = 40000;
  constexpr double kSampleStepS = 0.0173;  // a 692 s record, far longer than 1 / df = 20 s
  for (int i = 0; i < kSamples; ++i) var += std::pow(g1.velocity_fluctuation_mps(i * kSampleStepS), 2);
  var /= kSamples;
  const double df = o.max_frequency_hz / o.n_components;
  for (int k = 1; k <= o.n_components; ++k) expected += hil::plant::kaimal_spectrum(k * df, o) * df;
  EXPECT_NEAR(var, expected, 0.05 * expected);
  hil::plant::PlantIntegrator integrator(model, {}, {std::make_shared<hil::plant::GustLoad>(g1)});
  integrator.advance_to(0.5);
  EXPECT_NE(integrator.external_J(), 0.0);
  EXPECT_LT(std::abs(integrator.energy_residual_J()), 1e-6 * integrator.initial_hamiltonian_J());
}

TEST(ModelIdentity, HashesAreStableAndSensitive) {
  auto model = t::chain_model(3, 1);
  const std::string h = hil::model::matrix_hash(model);
  EXPECT_EQ(h.size(), 16u);
  EXPECT_EQ(h, hil::model::matrix_hash(model));
  model.Q(0, 0) *= 1.0 + 1e-15;
  EXPECT_NE(h, hil::model::matrix_hash(model));
  EXPECT_EQ(hil::model::hex64(hil::model::fnv1a64("a", 1)), "af63dc4c8601ec8c");  // FNV-1a 64 test vector
  const auto info = hil::plant::make_model_info(model, "", 0.01, 0.001);
  EXPECT_EQ(info.n_state(), 6u);
  EXPECT_EQ(info.building_hash(), "none");
}

}  // namespace
