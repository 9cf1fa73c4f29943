// actuator_gw's loop (actuator_gw/gateway_loop.hpp) on a simulated clock, against simulated cylinder nodes on
// an in-process bus: the lockstep start-up, ticks on the grid, one SYNC per command in lockstep, lost periods,
// commands queued at a link recovery, send drops by cause, the RPDO log, the ideal cylinders, the reports.
#include "actuator_gw/gateway_loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <deque>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <sstream>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/cylinder_node.hpp"
#include "actuator_gw/cylinder_group.hpp"
#include "idl/actuator_status.hpp"
#include "idl/json.hpp"
#include "idl/registry.hpp"

namespace hil::can {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kPeriodNs = 10 * kMs;
constexpr int64_t kT0 = 1'000 * kMs;                       // the monotonic clock at the start of the run
constexpr int64_t kRealtimeOffset = 1'797'000'000'000'000'000;  // CLOCK_REALTIME - CLOCK_MONOTONIC

CanConfig two_buses() {
  CanConfig c;
  c.source = "test";
  for (int i = 0; i < 3; ++i) {
    CylinderSpec s;
    s.name = std::string(1, static_cast<char>('A' + i));
    s.interface = i < 2 ? "vcan0" : "vcan1";
    s.node_id = i + 1;
    s.dynamics.force_max_N = 1000.0;
    s.dynamics.time_constant_s = 0.0;
    c.cylinders.push_back(s);
  }
  return c;
}

// The simulated clock, the command queue and everything the loop published.
struct FakeIo final : GatewayIo {
  struct Arrival {
    int64_t at_ns;
    CommandSample command;
  };
  int64_t clock = kT0;
  std::deque<Arrival> queue;  // in arrival order
  CanBus* bus = nullptr;      // handed out by open_bus
  std::function<bool()> stop = [] { return false; };
  int64_t writer_at_ns = 0;   // lockstep start-up: mpc/command has a writer from then on
  std::deque<std::string> rejections;

  std::vector<std::string> calls;  // open_outputs, open_bus, started, in order
  std::vector<std::string> opened_interfaces;
  int opened_min_txqueuelen = 0;
  std::vector<StateSample> states;
  std::vector<HealthReport> health;
  std::string started;
  uint64_t dropped = 0;

  std::optional<int64_t> next_arrival() const {
    if (queue.empty()) return std::nullopt;
    return queue.front().at_ns;
  }
  bool await_command_writer(std::chrono::milliseconds timeout) override {
    calls.push_back("await");
    if (clock >= writer_at_ns) return true;
    clock += std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
    return clock >= writer_at_ns;
  }
  bool take_command(CommandSample& c, std::chrono::milliseconds timeout) override {
    if (!queue.empty() && queue.front().at_ns > clock && timeout.count() > 0)
      clock = std::min(queue.front().at_ns, clock + std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count());
    else if (queue.empty() || queue.front().at_ns > clock)
      clock += std::chrono::duration_cast<std::chrono::nanoseconds>(timeout).count();
    if (queue.empty() || queue.front().at_ns > clock) return false;
    c = queue.front().command;
    queue.pop_front();
    return true;
  }
  uint64_t drop_queued_commands() override {
    uint64_t n = 0;
    while (!queue.empty() && queue.front().at_ns <= clock) {
      queue.pop_front();
      ++n;
    }
    dropped += n;
    return n;
  }
  std::optional<std::string> participant_rejected() override {
    if (rejections.empty()) return std::nullopt;
    auto t = rejections.front();
    rejections.pop_front();
    return t;
  }
  CanBus& open_bus(const std::vector<std::string>& interfaces, int min_txqueuelen) override {
    calls.push_back("open_bus");
    opened_interfaces = interfaces;
    opened_min_txqueuelen = min_txqueuelen;
    return *bus;
  }
  void open_outputs() override { calls.push_back("open_outputs"); }
  std::optional<int64_t> clock_delta_ns;  // what command_clock_delta_min_ns reports
  std::optional<int64_t> command_clock_delta_min_ns() override { return clock_delta_ns; }
  void publish_state(const StateSample& s) override { states.push_back(s); }
  void publish_health(const HealthReport& r) override { health.push_back(r); }
  void report_started(const std::string& text) override {
    calls.push_back("started");
    started = text;
  }
  int64_t now_ns() override { return clock; }
  int64_t realtime_ns() override { return clock + kRealtimeOffset; }
  bool stop_requested() override { return stop(); }

  // A command per control period from `first` on: stamp k x period (simulation time), valid for 2 periods,
  // arriving 1 ms after the k-th grid point of the run.
  void commands_every_period(int count, double force_N = 100.0) {
    for (int k = 0; k < count; ++k) {
      CommandSample s;
      s.stamp_ns = static_cast<uint64_t>(k * kPeriodNs);
      s.seq = static_cast<uint64_t>(k);
      s.force_N = {force_N, -force_N, force_N};
      s.valid_until_ns = s.stamp_ns + 2 * kPeriodNs;
      queue.push_back({kT0 + k * kPeriodNs + kMs, s});
    }
  }
  std::size_t count(uint32_t code) const {
    return static_cast<std::size_t>(std::count_if(health.begin(), health.end(), [&](const auto& h) { return h.code == code; }));
  }
};

// The bus: frames the loop sends reach the nodes of their interface, the nodes' answers come back at the next
// receive. receive() waits on the simulated clock until its timeout or the next command's arrival (the
// eventfd wake-up). maintain() and link_up() cost 100 us each (system calls).
struct FakeBus final : CanBus {
  FakeBus(FakeIo& io, const CanConfig& config) : io(io) {
    names = {"vcan0", "vcan1"};
    for (const auto& s : config.cylinders) {
      CylinderNodeConfig nc;
      nc.name = s.name;
      nc.node_id = static_cast<uint8_t>(s.node_id);
      nc.dynamics = s.dynamics;
      nodes.push_back(std::make_unique<CylinderNode>(nc));
      node_iface.push_back(s.interface == "vcan0" ? 0 : 1);
    }
    for (auto& n : nodes) n->power_on(0.0);  // booted before the gateway: it starts them (NMT) at its start
    tx.resize(2);
    txq.resize(2);
  }
  FakeIo& io;
  std::vector<std::string> names;
  std::vector<std::unique_ptr<CylinderNode>> nodes;
  std::vector<std::size_t> node_iface;
  std::vector<ReceivedFrame> to_gateway;
  std::vector<TxStats> tx;
  std::vector<TxQueueInfo> txq;
  std::vector<TransportError> warnings;
  std::function<bool(std::size_t, int64_t)> up = [](std::size_t, int64_t) { return true; };
  // Fails sends on an interface: errno for (interface, now), 0 = sent.
  std::function<int(std::size_t, int64_t)> send_errno = [](std::size_t, int64_t) { return 0; };
  std::vector<std::pair<int64_t, OutgoingFrame>> sent;  // what went onto the bus, with the clock
  int64_t jump_at_ns = -1, jump_ns = 0;                  // one stall of the loop (a receive that returns late)

  void answer(std::size_t iface, const std::vector<CanFrame>& frames) {
    for (const auto& f : frames) to_gateway.push_back({iface, f, 0});
  }
  std::size_t size() const override { return names.size(); }
  const std::string& interface_name(std::size_t i) const override { return names.at(i); }
  std::vector<ReceivedFrame> receive(int64_t timeout_ns, std::vector<TransportError>*) override {
    if (to_gateway.empty()) {
      int64_t until = io.clock + timeout_ns;
      if (auto a = io.next_arrival(); a && *a > io.clock) until = std::min(until, *a);
      if (jump_at_ns >= 0 && io.clock >= jump_at_ns) {
        until = io.clock + jump_ns;
        jump_at_ns = -1;
      }
      io.clock = std::max(io.clock, until);
      for (std::size_t i = 0; i < nodes.size(); ++i)
        answer(node_iface[i], nodes[i]->poll(static_cast<double>(io.clock - kT0) * 1e-9));
    }
    return std::exchange(to_gateway, {});
  }
  std::size_t send_batch(std::size_t i, const std::vector<CanFrame>& frames, TransportError* error) override {
    if (const int e = up(i, io.clock) ? send_errno(i, io.clock) : ENETDOWN) {
      (e == ENOBUFS ? tx[i].dropped_enobufs : tx[i].dropped_other) += frames.size();
      if (error) *error = {i, e, names[i] + ": send failed (errno " + std::to_string(e) + ")"};
      return 0;
    }
    for (const auto& f : frames) {
      sent.push_back({io.clock, {i, f}});
      for (std::size_t n = 0; n < nodes.size(); ++n)
        if (node_iface[n] == i) answer(i, nodes[n]->receive(f));
    }
    tx[i].sent += frames.size();
    return frames.size();
  }
  bool link_up(std::size_t i) const override {
    io.clock += 100'000;
    return up(i, io.clock);
  }
  std::vector<std::size_t> maintain() override {
    io.clock += 100'000;
    return {};
  }
  const TxStats& tx_stats(std::size_t i) const override { return tx.at(i); }
  const TxQueueInfo& tx_queue(std::size_t i) const override { return txq.at(i); }
  std::vector<TransportError> take_warnings() override { return std::exchange(warnings, {}); }

  std::size_t syncs(std::size_t iface) const {
    return static_cast<std::size_t>(std::count_if(sent.begin(), sent.end(), [&](const auto& s) {
      return s.second.interface_index == iface && s.second.frame.id == kCobSync;
    }));
  }
  std::vector<int64_t> sync_times(std::size_t iface) const {
    std::vector<int64_t> t;
    for (const auto& s : sent)
      if (s.second.interface_index == iface && s.second.frame.id == kCobSync) t.push_back(s.first);
    return t;
  }
  // Every force setpoint an RPDO1 carried on the bus.
  // The force setpoints of every RPDO1 sent (on interface `only` when given).
  std::vector<int32_t> setpoints(std::optional<std::size_t> only = std::nullopt) const {
    std::vector<int32_t> out;
    for (const auto& s : sent) {
      if (only && s.second.interface_index != *only) continue;
      const DecodeResult d = decode(s.second.frame);
      if (d.ok() && std::holds_alternative<Rpdo>(*d.message)) out.push_back(std::get<Rpdo>(*d.message).force_setpoint_N);
    }
    return out;
  }
};

struct Harness {
  explicit Harness(GatewayOptions options = {}, GatewayLoopConfig lc = {}) : options(options), lc(std::move(lc)) {
    io.bus = &bus;
  }
  CanConfig config = two_buses();
  GatewayOptions options;
  GatewayLoopConfig lc;
  FakeIo io;
  FakeBus bus{io, config};
  GatewaySummary run(double duration_s) {
    lc.duration_s = duration_s;
    GatewayLoop loop(config, options, lc);
    return loop.run(io);
  }
};

GatewayOptions lockstep() {
  GatewayOptions o;
  o.sync_on_command = true;
  return o;
}

// The SYNC grid running free (no phase lock): the grid tests below.
GatewayLoopConfig free_grid() {
  GatewayLoopConfig lc;
  lc.sync_phase_lock = false;
  return lc;
}

TEST(GatewayLoop, PeriodicSyncsOnTheGridAndPublishesTheCylindersState) {
  Harness r({}, free_grid());
  r.bus.warnings.push_back({1, 0, "vcan1: txqueuelen 10 < 64 and cannot be raised"});
  r.io.commands_every_period(10, 400.0);
  const auto s = r.run(0.1);
  EXPECT_EQ(s.end, GatewaySummary::End::kDuration);
  // Outputs first, then the bus, then "started" (stamp 0, through the Io's report_started).
  EXPECT_EQ(r.io.calls, (std::vector<std::string>{"open_outputs", "open_bus", "started"}));
  EXPECT_EQ(r.io.opened_interfaces, (std::vector<std::string>{"vcan0", "vcan1"}));
  EXPECT_EQ(r.io.opened_min_txqueuelen, 64);
  EXPECT_EQ(r.io.started, "actuator_gw started: 3 cylinders on 2 interface(s); NMT start sent");
  EXPECT_EQ(r.io.count(health::kTxQueueShort), 1u);
  // Ticks on the grid: deadline k = start + k periods, one SYNC per interface each, none late or missed.
  const auto& c = s.counters;
  EXPECT_EQ(c.ticks, 10u);  // the grid points 10 .. 100 ms
  EXPECT_EQ(c.syncs, c.ticks);
  EXPECT_EQ(r.bus.syncs(0), c.ticks);
  EXPECT_EQ(r.bus.syncs(1), c.ticks);
  const auto t = r.bus.sync_times(0);
  ASSERT_EQ(t.size(), c.ticks);
  for (std::size_t k = 0; k < t.size(); ++k) {  // a tick with a link check sends 300 us later (its system calls)
    EXPECT_GE(t[k], kT0 + static_cast<int64_t>(k + 1) * kPeriodNs) << k;
    EXPECT_LE(t[k], kT0 + static_cast<int64_t>(k + 1) * kPeriodNs + 300'000) << k;
  }
  EXPECT_EQ(c.periods_missed, 0u);
  EXPECT_EQ(c.tick_late_max_us, 0.0);
  EXPECT_EQ(c.period_ns, kPeriodNs);
  EXPECT_EQ(c.tick_grid_realtime_ns, kT0 + kPeriodNs + kRealtimeOffset);
  // The state of every SYNC, the forces commanded (time constant 0).
  EXPECT_EQ(c.states, r.io.states.size());
  ASSERT_GE(r.io.states.size(), 8u);
  EXPECT_EQ(r.io.states.back().force_N, (std::vector<double>{400.0, -400.0, 400.0}));
  EXPECT_EQ(c.commands, 10u);
  EXPECT_EQ(s.stamp_ns(), static_cast<uint64_t>(9 * kPeriodNs)) << "the finished event: the newest command's stamp";
  EXPECT_EQ(c.health_events, r.io.health.size() + 1) << "every event published, and \"started\"";
  const auto j = hil::Json::parse(s.to_json());
  EXPECT_EQ(j["ticks"], 10);
  EXPECT_EQ(j["tx"].size(), 2u);
  EXPECT_EQ(j["tx"][0]["interface"], "vcan0");
  EXPECT_EQ(j["tx"][0]["sent"], r.bus.tx[0].sent);
  EXPECT_EQ(j["frames_sent"], r.bus.tx[0].sent + r.bus.tx[1].sent);
  EXPECT_GT(j["frames_received"].get<int64_t>(), 0);
}

TEST(GatewayLoop, LockstepOffersTheOutputsOnlyOnceACommandHasAWriter) {
  Harness r(lockstep());
  r.io.writer_at_ns = kT0 + 2500 * kMs;  // the mpc creates its writer 2.5 s later
  r.io.commands_every_period(3);
  for (auto& a : r.io.queue) a.at_ns += 2500 * kMs;
  r.run(0.05);
  EXPECT_EQ(r.io.calls, (std::vector<std::string>{"await", "await", "await", "open_outputs", "open_bus", "started"}));
}

TEST(GatewayLoop, AStopDuringTheLockstepStartUpWaitStartsNothing) {
  Harness r(lockstep());
  r.io.writer_at_ns = kT0 + 3600'000 * kMs;
  int polls = 0;
  r.io.stop = [&] { return ++polls > 2; };
  const auto s = r.run(0.0);
  EXPECT_EQ(s.end, GatewaySummary::End::kNotStarted);
  EXPECT_EQ(r.io.calls, (std::vector<std::string>{"await", "await", "await"}));
  EXPECT_TRUE(r.io.health.empty());
  EXPECT_TRUE(r.bus.sent.empty());
}

TEST(GatewayLoop, LockstepSendsOneSyncPerCommandAndALostPeriodIsNoEvent) {
  Harness r(lockstep());
  r.io.commands_every_period(20);
  r.bus.jump_at_ns = kT0 + 55 * kMs;  // the loop stalls for 250 ms once
  r.bus.jump_ns = 250 * kMs;
  const auto s = r.run(0.5);
  EXPECT_EQ(s.counters.commands, 20u);
  EXPECT_EQ(r.bus.syncs(0), 20u);
  EXPECT_EQ(s.counters.syncs, 20u);
  // Before the stall one complete state per command; the 14 commands queued during it go out in one batch
  // (14 SYNCs), and the state after them is the newest command's.
  ASSERT_EQ(r.io.states.size(), 7u);
  for (std::size_t k = 0; k < 6; ++k) {
    EXPECT_EQ(r.io.states[k].seq, k);
    EXPECT_TRUE(r.io.states[k].complete) << k;
  }
  EXPECT_EQ(r.io.states[6].seq, 19u);
  EXPECT_GE(s.counters.periods_missed, 20u);
  EXPECT_EQ(r.io.count(health::kPeriodsMissed), 0u);
}

TEST(GatewayLoop, PeriodicReportsLostPeriodsAndKeepsTheGrid) {
  Harness r({}, free_grid());
  r.io.commands_every_period(60);
  r.bus.jump_at_ns = kT0 + 55 * kMs;
  r.bus.jump_ns = 250 * kMs;
  const auto s = r.run(0.5);
  // The tick of 70 ms is made at 310.3 ms (the stall began after the link check of 60 ms): 80 .. 310 ms skipped.
  EXPECT_EQ(r.io.count(health::kPeriodsMissed), 1u);
  EXPECT_GT(s.counters.tick_late_max_us, 4000.0);
  // After the stall the SYNCs are on the grid again.
  const auto t = r.bus.sync_times(0);
  ASSERT_GT(t.size(), 3u);
  EXPECT_EQ((t.back() - kT0) % kPeriodNs, 0);
  EXPECT_EQ(s.counters.periods_missed, 24u);
  EXPECT_EQ(s.counters.ticks + s.counters.periods_missed, 50u);
  // The stall is the one wake-up later than 5 ms, listed with the realtime clock at which the loop woke.
  const auto& ev = s.counters.timing.wake_late.events;
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(s.counters.timing.wake_late.over_5ms, 1u);
  EXPECT_GT(ev[0].second, 240 * kMs);
  EXPECT_LE(ev[0].second, 250 * kMs);
  EXPECT_GE(ev[0].first - kRealtimeOffset, kT0 + 55 * kMs + 250 * kMs);
  EXPECT_LE(ev[0].first - kRealtimeOffset, kT0 + 320 * kMs);
}

// The phase lock (the default): commands arriving 1 ms after each free grid point (9 ms before the next SYNC)
// move the grid 2 ms later, 0.5 ms a period, until each command goes out 1 ms (the margin) after it arrived.
TEST(GatewayLoop, PeriodicPhaseLockMovesTheSyncsToTheCommandsArrival) {
  Harness r;
  r.io.commands_every_period(30);
  const auto s = r.run(0.3);
  const auto t = r.bus.sync_times(0);
  ASSERT_GT(t.size(), 20u);
  for (std::size_t k = 1; k < t.size(); ++k) {
    EXPECT_GE(t[k] - t[k - 1], kPeriodNs - 300'000) << k << ": the period changes by at most the slew (+ link checks)";
    EXPECT_LE(t[k] - t[k - 1], kPeriodNs + 500'000 + 300'000) << k;
  }
  for (std::size_t k = 10; k < t.size(); ++k) {  // locked: 2 ms after the old grid, 1 ms after the arrival
    const int64_t phase = (t[k] - kT0) % kPeriodNs;
    EXPECT_GE(phase, 2 * kMs) << k;
    EXPECT_LE(phase, 2 * kMs + 300'000) << k;
  }
  EXPECT_EQ(s.counters.sync_phase_moves, 4u);
  EXPECT_EQ(s.counters.sync_phase_moved_us, 2000.0);
  EXPECT_NEAR(s.counters.sync_lead_median_us, 1000.0, 300.0);
  EXPECT_EQ(s.counters.periods_missed, 0u);
  const auto j = hil::Json::parse(s.to_json());
  EXPECT_EQ(j["sync_phase_moves"], 4);
}

// vcan0 down from 30 ms to 130 ms (link checks, every 50 ms at ticks, at 10, 60, 110, 160 ms see it), one
// command of 300 N per period, and a command of 777 N (seq 99) that arrives while the link check of 160 ms runs
// (its system calls take 100 us each): it was made before the recovery.
void flap_vcan0_with_a_command_from_before_the_recovery(Harness& r) {
  r.bus.up = [](std::size_t i, int64_t now) { return i != 0 || now < kT0 + 30 * kMs || now >= kT0 + 130 * kMs; };
  r.io.commands_every_period(25, 300.0);
  CommandSample old;
  old.stamp_ns = 15 * kPeriodNs;
  old.seq = 99;
  old.force_N = {777.0, 777.0, 777.0};
  old.valid_until_ns = 100 * kPeriodNs;
  auto at = std::find_if(r.io.queue.begin(), r.io.queue.end(), [](const auto& a) { return a.at_ns > kT0 + 160 * kMs; });
  r.io.queue.insert(at, {kT0 + 160 * kMs + 150'000, old});
}

TEST(GatewayLoop, CommandsQueuedWhenALinkComesBackAreDroppedNotSent) {
  Harness r({}, free_grid());  // the link checks' times are the free grid's
  flap_vcan0_with_a_command_from_before_the_recovery(r);
  const auto s = r.run(0.25);
  EXPECT_EQ(s.counters.commands_dropped_at_recovery, 1u);
  EXPECT_EQ(r.io.dropped, 1u);
  const auto sp = r.bus.setpoints();
  EXPECT_EQ(std::count(sp.begin(), sp.end(), 777), 0) << "the queued command never reached the bus";
  EXPECT_GT(std::count(sp.begin(), sp.end(), 300), 0);
  EXPECT_EQ(r.io.count(health::kLinkDown), 1u);
  EXPECT_EQ(r.io.count(health::kLinkUp), 1u);
}

TEST(GatewayLoop, LockstepAnswersACommandQueuedAtARecoveryWithHoldAndItsState) {
  Harness r(lockstep());
  flap_vcan0_with_a_command_from_before_the_recovery(r);
  const auto s = r.run(0.3);
  EXPECT_EQ(s.counters.commands_dropped_at_recovery, 0u);
  EXPECT_EQ(r.io.dropped, 0u);
  EXPECT_EQ(s.counters.commands, 26u) << "every command taken, the old one too";
  EXPECT_EQ(s.counters.syncs, 26u) << "one SYNC per command: the plant's tick of the old one is answered";
  // vcan0 came back: its cylinders never get the old command; vcan1 never went down: its cylinder applies it.
  const auto sp0 = r.bus.setpoints(0);
  EXPECT_EQ(std::count(sp0.begin(), sp0.end(), 777), 0) << "the command made before the recovery never reached vcan0";
  EXPECT_GT(std::count(sp0.begin(), sp0.end(), 300), 0);
  const auto sp1 = r.bus.setpoints(1);
  EXPECT_EQ(std::count(sp1.begin(), sp1.end(), 777), 1);
  EXPECT_TRUE(std::any_of(r.io.states.begin(), r.io.states.end(), [](const auto& st) { return st.seq == 99; }))
      << "its state went out";
}

TEST(GatewayLoop, SendDropsAreReportedByTheirCause) {
  Harness r;
  // vcan1's queue is full from 20 to 40 ms (ENOBUFS: 818), then vcan0 fails otherwise (ENODEV: 815).
  r.bus.send_errno = [](std::size_t i, int64_t now) {
    if (i == 1 && now >= kT0 + 20 * kMs && now < kT0 + 40 * kMs) return ENOBUFS;
    if (i == 0 && now >= kT0 + 60 * kMs && now < kT0 + 70 * kMs) return ENODEV;
    return 0;
  };
  r.io.commands_every_period(10);
  const auto s = r.run(0.1);
  EXPECT_EQ(r.io.count(health::kTxDropped), 1u) << "rate-limited: once per second per interface";
  EXPECT_GE(r.io.count(health::kTransportError), 1u);
  EXPECT_EQ(s.counters.frames_dropped, r.bus.tx[0].dropped() + r.bus.tx[1].dropped());
  EXPECT_GT(r.bus.tx[1].dropped_enobufs, 0u);
  EXPECT_EQ(s.counters.tx[1].dropped_enobufs, r.bus.tx[1].dropped_enobufs);
}

TEST(GatewayLoop, TheRpdoLogNotesWhenEachCommandFirstWentOut) {
  GatewayLoopConfig lc = free_grid();  // the RPDO times of the free grid
  lc.rpdo_log_path = ::testing::TempDir() + "gateway_loop_test_rpdo.csv";
  Harness r({}, lc);
  r.io.commands_every_period(5);
  for (std::size_t k = 0; k < r.io.queue.size(); ++k) {  // the command's way here, as the DDS reader gives it
    r.io.queue[k].command.source_realtime_ns = 1'000 + static_cast<int64_t>(k);
    r.io.queue[k].command.reception_realtime_ns = 2'000 + static_cast<int64_t>(k);
  }
  // A sixth command 0.5 ms after the fifth, before the fifth's slot: it supersedes the fifth, which is never sent.
  CommandSample late = r.io.queue.back().command;
  late.seq = 5;
  r.io.queue.push_back({r.io.queue.back().at_ns + 500'000, late});
  const auto s = r.run(0.1);
  ASSERT_EQ(s.rpdo_sent.size(), 6u) << "a row per command taken";
  for (std::size_t k = 0; k < s.rpdo_sent.size(); ++k) {
    EXPECT_EQ(s.rpdo_sent[k].seq, k);
    EXPECT_EQ(s.rpdo_sent[k].source_realtime_ns, 1'000 + static_cast<int64_t>(std::min<std::size_t>(k, 4)));
    EXPECT_EQ(s.rpdo_sent[k].reception_realtime_ns, 2'000 + static_cast<int64_t>(std::min<std::size_t>(k, 4)));
    // Taken in the iteration of its arrival, 1 ms after grid point k (the sixth 0.5 ms after the fifth).
    const int64_t arrival = kT0 + static_cast<int64_t>(std::min<std::size_t>(k, 4)) * kPeriodNs + kMs + (k == 5 ? 500'000 : 0);
    EXPECT_EQ(s.rpdo_sent[k].taken_realtime_ns - kRealtimeOffset, arrival) << k;
    if (k == 4) {
      EXPECT_EQ(s.rpdo_sent[k].sent_realtime_ns, 0) << "superseded before its slot: never sent";
      continue;
    }
    // Periodic: a command arriving 1 ms after grid point k goes out at the tick k + 1.
    const int64_t tick = kT0 + static_cast<int64_t>(std::min<std::size_t>(k, 4) + 1) * kPeriodNs;
    EXPECT_GE(s.rpdo_sent[k].sent_realtime_ns - kRealtimeOffset, tick) << k;
    EXPECT_LE(s.rpdo_sent[k].sent_realtime_ns - kRealtimeOffset, tick + 300'000) << k;
  }
  std::ifstream in(lc.rpdo_log_path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str().rfind("stamp_ns,seq,sent_realtime_ns,source_realtime_ns,reception_realtime_ns,"
                             "taken_realtime_ns\n0,0,", 0),
            0u)
      << text.str();
  std::remove(lc.rpdo_log_path.c_str());

  GatewayLoopConfig unwritable;
  unwritable.rpdo_log_path = ::testing::TempDir() + std::string("missing-dir") + "/rpdo.csv";
  Harness u({}, unwritable);
  u.io.commands_every_period(2);
  EXPECT_EQ(u.run(0.05).rpdo_sent.size(), 2u) << "a log that cannot be written is logged, not fatal";
}

TEST(GatewayLoop, IdealCylindersAreTheClampedCommandWithoutABus) {
  GatewayLoopConfig lc;
  lc.cylinders = GatewayLoopConfig::Cylinders::kIdeal;
  Harness r({}, lc);
  r.io.commands_every_period(3, 2000.0);  // beyond force_max_N: clamped to 1000 N
  r.io.queue[1].command.force_N = {1.0, 2.0};  // wrong length: rejected
  r.io.rejections.push_back("participant 'rogue' failed authentication");
  const auto s = r.run(0.05);
  EXPECT_EQ(r.io.calls, (std::vector<std::string>{"open_outputs", "started"}));
  EXPECT_EQ(r.io.started, "actuator_gw started with ideal cylinders (3)");
  ASSERT_EQ(r.io.states.size(), 2u);
  EXPECT_EQ(r.io.states[0].force_N, (std::vector<double>{1000.0, -1000.0, 1000.0}));
  EXPECT_EQ(r.io.states[1].seq, 2u);
  EXPECT_EQ(r.io.count(health::kCommandRejected), 1u);
  EXPECT_EQ(r.io.count(hil::codes::dds::kHealthParticipantRejected), 1u);
  EXPECT_EQ(r.io.health[0].severity, HealthSeverity::kError);
  EXPECT_EQ(s.to_json(), "{\"cylinders\":\"ideal\",\"commands\":3,\"commands_rejected\":1,\"states\":2,\"health_events\":3}");
}

TEST(GatewayLoop, TheTxQueueAnInterfaceNeeds) {
  CanConfig c;
  for (int i = 0; i < 40; ++i) {
    CylinderSpec s;
    s.name = "C" + std::to_string(i);
    s.interface = i < 28 ? "vcan0" : "vcan1";
    s.node_id = i % 28 + 1;
    c.cylinders.push_back(s);
  }
  EXPECT_EQ(min_txqueuelen(c, {"vcan0", "vcan1"}), 64) << "(28 + 1) x 2 = 58, at least 64";
  for (auto& s : c.cylinders) s.interface = "vcan0";
  EXPECT_EQ(min_txqueuelen(c, {"vcan0"}), 82) << "(40 + 1) x 2";
}

// One gateway of two (actuator_gw --interface vcan0): the building's command at full width, only A and B on
// the bus, the state at full width with C not carried (docs/actuator_gw.md, "Several gateways").
TEST(GatewayLoop, AGatewayOfOneInterfaceGroupDrivesOnlyItsCylindersAndPublishesThemAtFullWidth) {
  const CanConfig building = two_buses();
  const CylinderGroup group(building, {"vcan0"});
  EXPECT_EQ(group.width(), 3u);
  EXPECT_EQ(group.indices(), (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(group.describe(), "interface vcan0: 2 of 3 cylinders");
  FakeIo io;
  FakeBus bus{io, group.config()};
  bus.names = {"vcan0"};  // the group's only interface
  bus.tx.resize(1);
  bus.txq.resize(1);
  io.bus = &bus;
  io.commands_every_period(5, 400.0);                  // {400, -400, 400}: A 400 N, B -400 N
  io.queue[2].command.force_N = {1.0, 2.0};            // the width of the group, not the building's: rejected
  io.queue[3].command.force_N = {1.0, 2.0, 3.0, 4.0};  // wider than the building: rejected
  io.clock_delta_ns = -30'600'000;
  GroupGatewayIo gio(io, group);
  GatewayLoopConfig lc;
  lc.duration_s = 0.05;
  GatewayLoop loop(group.config(), lockstep(), lc);
  const auto s = loop.run(gio);
  EXPECT_EQ(io.opened_interfaces, (std::vector<std::string>{"vcan0"}));
  EXPECT_EQ(io.started, "actuator_gw started: 2 cylinders on 1 interface(s); NMT start sent (interface vcan0: 2 of 3 cylinders)");
  EXPECT_EQ(bus.syncs(1), 0u) << "nothing on vcan1";
  const auto sp = bus.setpoints(0);
  ASSERT_FALSE(sp.empty());
  for (int32_t f : sp) EXPECT_TRUE(f == 400 || f == -400 || f == 0) << f;  // 0: HOLD frames
  EXPECT_EQ(io.count(health::kCommandRejected), 1u) << "the second within the same second is rate-limited";
  bool named_widths = false;
  for (const auto& h : io.health)
    if (h.code == health::kCommandRejected && h.text.find("2 forces for the building's 3 cylinders") != std::string::npos)
      named_widths = true;
  EXPECT_TRUE(named_widths);
  ASSERT_FALSE(io.states.empty());
  for (const auto& st : io.states) {
    ASSERT_EQ(st.force_N.size(), 3u);
    EXPECT_EQ(st.status[2], hil::dds::kStatusNotCarried);
    EXPECT_EQ(st.force_N[2], 0.0);
    EXPECT_EQ(st.stroke_m[2], 0.0);
    EXPECT_FALSE(hil::dds::actuator_status_not_carried(st.status[0]));
    EXPECT_FALSE(hil::dds::actuator_status_not_carried(st.status[1]));
  }
  EXPECT_EQ(io.states.front().force_N[0], 400.0);
  EXPECT_EQ(io.states.front().force_N[1], -400.0);
  EXPECT_EQ(s.counters.commands, 5u);
  // The clock figure of the report's clock offsets comes through the group (it was lost once: null).
  EXPECT_EQ(s.counters.command_clock_delta_min_ns, std::optional<int64_t>(-30'600'000));
  EXPECT_THROW(CylinderGroup(building, {"vcan7"}), CanConfigError);
  EXPECT_THROW(CylinderGroup(building, {}), CanConfigError);
}

// The planned inputs (docs/mpc.md, "Planned inputs") are narrowed row by row like the command.
TEST(GatewayLoop, AnInterfaceGroupTakesItsCylindersOfEveryPlannedRow) {
  const CylinderGroup group(two_buses(), {"vcan1"});  // C only
  CommandSample full;
  full.force_N = {1.0, 2.0, 3.0};
  full.plan_force_N = {11.0, 12.0, 13.0, 21.0, 22.0, 23.0};
  full.plan_step_ns = 10'000'000;
  const CommandSample g = group.narrow(full);
  EXPECT_TRUE(g.rejected.empty());
  EXPECT_EQ(g.force_N, (std::vector<double>{3.0}));
  EXPECT_EQ(g.plan_force_N, (std::vector<double>{13.0, 23.0}));
  EXPECT_EQ(g.plan_step_ns, 10'000'000u);
  full.plan_force_N.pop_back();  // not whole rows of the building's width
  EXPECT_NE(group.narrow(full).rejected.find("not whole rows of the building's 3 cylinders"), std::string::npos);
}

}  // namespace
}  // namespace hil::can
