// The gateway logic against simulated cylinder nodes on an in-process bus: start-up, commands to the bus,
// clamping, the watchdog, link loss and recovery, malformed and foreign frames, heartbeat loss, bus load.
#include "actuator_gw/gateway.hpp"

#include <gtest/gtest.h>

#include <set>

#include <cmath>
#include <memory>

#include "actuator_gw/cylinder_node.hpp"

namespace hil::can {
namespace {

constexpr int64_t kPeriodNs = 10'000'000;  // 10 ms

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

// Gateway + nodes; frames from one side reach the other (and all nodes of the same interface).
GatewayOptions lockstep_options() {
  GatewayOptions o;
  o.sync_on_command = true;
  return o;
}

struct Bench {
  explicit Bench(GatewayOptions options = {}) : gw(config, options) { init(); }
  CanConfig config = two_buses();
  Gateway gw;
  std::vector<std::unique_ptr<CylinderNode>> nodes;
  int64_t now = 0;
  std::vector<OutgoingFrame> sent;
  std::vector<HealthReport> health;

  void init() {
    for (const auto& s : config.cylinders) {
      CylinderNodeConfig nc;
      nc.name = s.name;
      nc.node_id = static_cast<uint8_t>(s.node_id);
      nc.dynamics = s.dynamics;
      nodes.push_back(std::make_unique<CylinderNode>(nc));
    }
    deliver(gw.start(now));
    for (std::size_t i = 0; i < nodes.size(); ++i) to_gateway(i, nodes[i]->power_on(0.0));
  }
  std::size_t iface_of(std::size_t node) const { return config.cylinders[node].interface == "vcan0" ? 0 : 1; }
  void to_gateway(std::size_t node, const std::vector<CanFrame>& frames) {
    for (const auto& f : frames) deliver(gw.on_frame({iface_of(node), f, 0}, now));
  }
  void deliver(const std::vector<OutgoingFrame>& frames) {
    for (const auto& o : frames) {
      sent.push_back(o);
      for (std::size_t i = 0; i < nodes.size(); ++i)
        if (iface_of(i) == o.interface_index) to_gateway(i, nodes[i]->receive(o.frame));
    }
  }
  void step() {
    now += kPeriodNs;
    for (std::size_t i = 0; i < nodes.size(); ++i) to_gateway(i, nodes[i]->poll(static_cast<double>(now) * 1e-9));
    deliver(gw.tick(now));
    for (auto& h : gw.take_health()) health.push_back(h);
  }
  void command(std::vector<double> f, uint64_t valid_for_ns = 2 * kPeriodNs, uint64_t seq = 1) {
    CommandSample s;
    s.stamp_ns = static_cast<uint64_t>(now);
    s.seq = seq;
    s.force_N = std::move(f);
    s.valid_until_ns = s.stamp_ns + valid_for_ns;
    deliver(gw.on_command(s, now));
    for (auto& h : gw.take_health()) health.push_back(h);
  }
  bool has(uint32_t code) const {
    for (const auto& h : health)
      if (h.code == code) return true;
    return false;
  }
  // The cylinders named (HealthReport::actuators) by the reports with this code and severity.
  std::set<std::string> named(uint32_t code, HealthSeverity severity) const {
    std::set<std::string> out;
    for (const auto& h : health)
      if (h.code == code && h.severity == severity) out.insert(h.actuators.begin(), h.actuators.end());
    return out;
  }
  std::vector<Rpdo> last_rpdos() const {
    std::vector<Rpdo> r;
    for (auto it = sent.rbegin(); it != sent.rend(); ++it) {
      const DecodeResult d = decode(it->frame);
      if (d.ok() && std::holds_alternative<Rpdo>(*d.message)) r.push_back(std::get<Rpdo>(*d.message));
      if (r.size() == nodes.size()) break;
    }
    return r;
  }
};

TEST(Gateway, StartsNodesCommandsThemAndReportsTheirState) {
  Bench b;
  for (const auto& n : b.nodes) EXPECT_EQ(n->nmt_state(), NmtState::kOperational);
  for (int k = 0; k < 5; ++k) {
    b.command({100.0, -200.0, 300.0}, 2 * kPeriodNs, static_cast<uint64_t>(k));
    b.step();
  }
  EXPECT_EQ(b.nodes[0]->device_state(), DeviceState::kActive);
  EXPECT_NEAR(b.nodes[1]->force_N(), -200.0, 1e-9);
  const auto s = b.gw.take_state();
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->complete);
  EXPECT_NEAR(s->force_N[2], 300.0, 1e-9);
  EXPECT_EQ(s->status[0], static_cast<uint8_t>(DeviceState::kActive));
  // Per interface: RPDOs first, then exactly one SYNC.
  std::size_t syncs0 = 0;
  for (const auto& o : b.sent)
    if (o.interface_index == 0 && o.frame.id == kCobSync) ++syncs0;
  EXPECT_EQ(syncs0, 5u);
}

TEST(Gateway, ClampsForcesBeyondTheLimitAndRejectsBadSamples) {
  Bench b;
  b.command({5000.0, -5000.0, 0.0});
  b.step();
  EXPECT_TRUE(b.has(health::kCommandClamped));
  for (const Rpdo& p : b.last_rpdos()) EXPECT_LE(std::abs(p.force_setpoint_N), 1000);
  b.health.clear();
  b.command({1.0, 2.0});  // wrong length
  EXPECT_TRUE(b.has(health::kCommandRejected));
  b.health.clear();
  b.command({1.0, std::nan(""), 3.0});
  EXPECT_TRUE(b.has(health::kCommandRejected));
}

TEST(Gateway, WatchdogHoldsEveryCylinderWithinOnePeriodPastValidUntil) {
  Bench b;
  b.command({500.0, 500.0, 500.0}, 3 * kPeriodNs);
  b.step();
  b.step();
  b.step();
  for (std::size_t i = 0; i < 3; ++i) EXPECT_FALSE(b.gw.holding(i));
  EXPECT_EQ(b.nodes[0]->device_state(), DeviceState::kActive);
  b.step();  // 4 periods after the stamp: past valid_until
  EXPECT_TRUE(b.has(health::kCommandStale));
  for (std::size_t i = 0; i < 3; ++i) EXPECT_TRUE(b.gw.holding(i));
  for (const auto& n : b.nodes) EXPECT_EQ(n->device_state(), DeviceState::kHold);
  for (const Rpdo& p : b.last_rpdos()) EXPECT_TRUE(p.control.hold);
  b.command({100.0, 100.0, 100.0});
  b.step();
  EXPECT_TRUE(b.has(health::kCommandResumed));
  EXPECT_EQ(b.nodes[2]->device_state(), DeviceState::kActive);
}

// Packetized predictive control: while no newer command comes, the k-th SYNC after a command carries its
// (k-1)-th planned row, and the command lasts its plan's rows beyond valid_until (idl/command_expiry.hpp).
TEST(Gateway, SendsTheCommandsPlannedInputsWhileTheNextIsLateThenHolds) {
  Bench b;
  CommandSample s;
  s.stamp_ns = static_cast<uint64_t>(b.now);
  s.seq = 7;
  s.force_N = {100.0, 200.0, 300.0};
  s.valid_until_ns = s.stamp_ns + 2 * kPeriodNs;
  s.plan_force_N = {110.0, 210.0, 310.0, 120.0, 220.0, 5000.0};  // two rows; the last force beyond the limit
  s.plan_step_ns = kPeriodNs;
  b.deliver(b.gw.on_command(s, b.now));
  for (auto& h : b.gw.take_health()) b.health.push_back(h);
  EXPECT_TRUE(b.has(health::kCommandClamped));  // the planned 5000 N, clamped to 1000 N
  auto setpoints = [&] {
    std::vector<int32_t> f(3);
    for (const Rpdo& p : b.last_rpdos()) f[p.node_id - 1u] = p.force_setpoint_N;
    return f;
  };
  b.step();  // the first SYNC after the command: force_N
  EXPECT_EQ(setpoints(), (std::vector<int32_t>{100, 200, 300}));
  b.step();  // the next command is late: the plan's first row
  EXPECT_EQ(setpoints(), (std::vector<int32_t>{110, 210, 310}));
  b.step();
  EXPECT_EQ(setpoints(), (std::vector<int32_t>{120, 220, 1000}));
  EXPECT_EQ(b.gw.planned_input_periods(), 2u);
  b.step();  // valid_until + 2 rows = stamp + 4 periods: the last row one period more, as force_N without a plan
  EXPECT_EQ(setpoints(), (std::vector<int32_t>{120, 220, 1000}));
  EXPECT_FALSE(b.has(health::kCommandStale));
  for (std::size_t i = 0; i < 3; ++i) EXPECT_FALSE(b.gw.holding(i));
  b.step();  // past the plan's end: every cylinder to HOLD
  EXPECT_TRUE(b.has(health::kCommandStale));
  for (std::size_t i = 0; i < 3; ++i) EXPECT_TRUE(b.gw.holding(i));
  for (const Rpdo& p : b.last_rpdos()) EXPECT_TRUE(p.control.hold);
  bool said_plan = false;
  for (const auto& h : b.health) said_plan |= h.code == health::kCommandStale && h.text.find("+ 2 planned periods") != std::string::npos;
  EXPECT_TRUE(said_plan);
  // A newer command replaces the plan at once.
  b.command({1.0, 2.0, 3.0}, 2 * kPeriodNs, 8);
  b.step();
  EXPECT_EQ(setpoints(), (std::vector<int32_t>{1, 2, 3}));
}

TEST(Gateway, RejectsAMalformedPlanAndKeepsThePreviousCommand) {
  struct Case {
    std::vector<double> plan;
    uint64_t step_ns;
  };
  // Not whole rows; not finite; a plan without a step.
  for (const Case& bad : {Case{{1.0, 2.0}, kPeriodNs}, Case{{1.0, std::nan(""), 3.0}, kPeriodNs}, Case{{1.0, 2.0, 3.0}, 0}}) {
    Bench b;
    b.command({100.0, 100.0, 100.0}, 2 * kPeriodNs, 1);
    CommandSample s;
    s.stamp_ns = static_cast<uint64_t>(b.now);
    s.seq = 2;
    s.force_N = {1.0, 2.0, 3.0};
    s.valid_until_ns = s.stamp_ns + 2 * kPeriodNs;
    s.plan_force_N = bad.plan;
    s.plan_step_ns = bad.step_ns;
    b.deliver(b.gw.on_command(s, b.now));
    for (auto& h : b.gw.take_health()) b.health.push_back(h);
    EXPECT_TRUE(b.has(health::kCommandRejected)) << bad.plan.size() << " planned forces, step " << bad.step_ns;
    b.step();
    for (const Rpdo& p : b.last_rpdos()) EXPECT_EQ(p.force_setpoint_N, 100);  // seq 1 still in force
  }
}

TEST(Gateway, NeverSendsAStaleCommandAfterTheInterfaceComesBack) {
  Bench b;
  b.command({400.0, 400.0, 400.0}, 1000 * kPeriodNs);  // valid for a long time
  b.step();
  b.deliver(b.gw.on_link(0, false, b.now));
  EXPECT_TRUE(b.gw.take_health().size() > 0);
  const std::size_t before = b.sent.size();
  b.step();
  for (std::size_t i = before; i < b.sent.size(); ++i) EXPECT_NE(b.sent[i].interface_index, 0u);
  b.deliver(b.gw.on_link(0, true, b.now));
  b.step();
  // The old command is still within valid_until, but vcan0's cylinders must hold until a fresh one.
  EXPECT_TRUE(b.gw.holding(0));
  EXPECT_TRUE(b.gw.holding(1));
  EXPECT_FALSE(b.gw.holding(2));
  // A sample made before the recovery but delivered after it (stamped in the past) is not fresh.
  {
    CommandSample late;
    late.stamp_ns = 1;
    late.seq = 2;
    late.force_N = {300.0, 300.0, 300.0};
    late.valid_until_ns = 1000 * kPeriodNs;
    b.deliver(b.gw.on_command(late, b.now));
    b.step();
    EXPECT_TRUE(b.gw.holding(0));
  }
  b.command({-400.0, -400.0, -400.0}, 1000 * kPeriodNs, 3);
  b.step();
  EXPECT_FALSE(b.gw.holding(0));
}

TEST(Gateway, MalformedAndForeignFramesOnlyRaiseHealthEvents) {
  Bench b;
  b.command({250.0, 250.0, 250.0}, 100 * kPeriodNs);
  b.step();
  CanFrame bad;
  bad.id = 0x181;
  bad.dlc = 3;  // TPDO with wrong DLC
  b.deliver(b.gw.on_frame({0, bad, 0}, b.now));
  CanFrame foreign = encode(Tpdo{42, {}, 999, 0});  // unconfigured node
  b.deliver(b.gw.on_frame({0, foreign, 0}, b.now));
  CanFrame other_master = encode(Rpdo{1, {true, false, false, false, 0}, 900});
  b.deliver(b.gw.on_frame({0, other_master, 0}, b.now));
  b.step();
  EXPECT_TRUE(b.has(health::kMalformedFrame));
  EXPECT_TRUE(b.has(health::kForeignFrame));
  EXPECT_EQ(b.gw.rejected_frames(), 3u);
  const auto s = b.gw.take_state();
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->force_N[0], 250.0, 1e-9);
}

TEST(Gateway, ReportsHeartbeatLossAndNodeFaults) {
  Bench b;
  b.command({100.0, 100.0, 100.0}, 1000 * kPeriodNs);
  b.nodes[1]->set_fault(CylinderFault::kSilent, true);
  b.to_gateway(0, b.nodes[0]->set_fault(CylinderFault::kPressureLoss, true));
  for (int k = 0; k < 50; ++k) b.step();
  EXPECT_TRUE(b.has(health::kHeartbeatLost));
  EXPECT_TRUE(b.has(health::kTpdoMissing));
  EXPECT_TRUE(b.has(health::kEmergency));
  EXPECT_TRUE(b.has(health::kNodeFault));
  // The events name their cylinders (HealthEvent::actuators): B is silent, A lost pressure.
  using Names = std::set<std::string>;
  EXPECT_EQ(b.named(health::kHeartbeatLost, HealthSeverity::kError), Names{"B"});
  EXPECT_EQ(b.named(health::kTpdoMissing, HealthSeverity::kError), Names{"B"});
  EXPECT_EQ(b.named(health::kEmergency, HealthSeverity::kError), Names{"A"});
  const auto s = b.gw.take_state();
  ASSERT_TRUE(s);
  EXPECT_FALSE(s->complete);
  EXPECT_TRUE(s->status[1] & kStatusNoFeedback);
  EXPECT_TRUE(s->status[1] & kStatusNodeLost);
  EXPECT_EQ(s->status[0] & 0x07, static_cast<uint8_t>(DeviceState::kFaultDisabled));
  // B speaks again: the restoring events name it.
  b.nodes[1]->set_fault(CylinderFault::kSilent, false);
  for (int k = 0; k < 50; ++k) b.step();
  EXPECT_EQ(b.named(health::kHeartbeatRestored, HealthSeverity::kInfo), Names{"B"});
  EXPECT_EQ(b.named(health::kTpdoMissing, HealthSeverity::kInfo), Names{"B"});
}

// Events that name cylinders are transitions their consumers track (the mpc takes a cylinder out of its problem
// and puts it back on them): none is suppressed as a repeat. A goes silent, then B, then both speak again,
// all within the repeat window (health_repeat_s, 1 s): each loss and each restoration is reported.
TEST(Gateway, EventsNamingCylindersAreNeverSuppressedAsRepeats) {
  Bench b;
  b.command({100.0, 100.0, 100.0}, 1000 * kPeriodNs);
  b.nodes[0]->set_fault(CylinderFault::kSilent, true);
  for (int k = 0; k < 5; ++k) b.step();
  b.nodes[1]->set_fault(CylinderFault::kSilent, true);
  for (int k = 0; k < 5; ++k) b.step();
  b.nodes[0]->set_fault(CylinderFault::kSilent, false);
  for (int k = 0; k < 5; ++k) b.step();
  b.nodes[1]->set_fault(CylinderFault::kSilent, false);
  for (int k = 0; k < 5; ++k) b.step();
  using Names = std::set<std::string>;
  EXPECT_EQ(b.named(health::kTpdoMissing, HealthSeverity::kError), (Names{"A", "B"})) << "both losses";
  EXPECT_EQ(b.named(health::kTpdoMissing, HealthSeverity::kInfo), (Names{"A", "B"})) << "both restorations";
}

TEST(Gateway, ComputesBusLoadPerInterface) {
  Bench b;
  for (int k = 0; k < 120; ++k) {
    b.command({1.0, 1.0, 1.0}, 2 * kPeriodNs, static_cast<uint64_t>(k));
    b.step();
  }
  EXPECT_TRUE(b.has(health::kBusLoad));
  // vcan0 per period: 2 RPDO (6 bytes) + SYNC (1 byte) + 2 TPDO (8 bytes) at 100 Hz, 1 Mbit/s.
  const double bits = 2 * frame_bits_on_wire(encode(Rpdo{})) + frame_bits_on_wire(encode(Sync{1})) +
                      2 * frame_bits_on_wire(encode(Tpdo{}));
  const double expected = 100.0 * bits * 100.0 / 1e6;
  EXPECT_GT(b.gw.bus_load_percent(0), 0.9 * expected);
  EXPECT_LT(b.gw.bus_load_percent(0), 1.2 * expected);  // plus heartbeats
  EXPECT_LT(b.gw.bus_load_percent(1), b.gw.bus_load_percent(0));
}

TEST(Gateway, LockstepSendsOneSyncPerCommandAndStampsTheStateWithIt) {
  Bench b(lockstep_options());
  const std::size_t before = b.sent.size();
  b.now += kPeriodNs;
  b.command({10.0, 20.0, 30.0}, 2 * kPeriodNs, 7);
  std::size_t syncs = 0;
  for (std::size_t i = before; i < b.sent.size(); ++i) syncs += b.sent[i].frame.id == kCobSync ? 1 : 0;
  EXPECT_EQ(syncs, 2u);  // one per interface, right away
  const auto s = b.gw.take_state();
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->complete);
  EXPECT_EQ(s->stamp_ns, static_cast<uint64_t>(b.now));
  EXPECT_EQ(s->seq, 7u);
  EXPECT_NEAR(s->force_N[1], 20.0, 1e-9);
  // tick() alone sends no SYNC in lockstep; after the lockstep timeout it sends HOLD once.
  const std::size_t mid = b.sent.size();
  b.step();
  for (std::size_t i = mid; i < b.sent.size(); ++i) EXPECT_NE(b.sent[i].frame.id, kCobSync);
  b.now += 2'000'000'000;
  b.step();
  EXPECT_TRUE(b.has(health::kCommandStale));
  EXPECT_TRUE(b.gw.holding(0));
  EXPECT_EQ(b.nodes[0]->device_state(), DeviceState::kHold);
}

// Lockstep with a silent cylinder: the state of a SYNC still goes out (the plant waits for it), after the
// feedback timeout at first and, once the cylinder is reported without TPDO, without waiting; a downed
// interface's cylinders are not waited for either.
TEST(Gateway, LockstepDoesNotWaitForACylinderThatCannotAnswer) {
  GatewayOptions o = lockstep_options();
  o.feedback_timeout_s = 0.5;
  o.lockstep_timeout_s = 100.0;
  o.heartbeat_timeout_s = 100.0;  // the TPDO supervision, not the heartbeat consumer, ends the waiting here
  Bench b(o);
  b.nodes[1]->set_fault(CylinderFault::kSilent, true);
  for (uint64_t k = 1; k <= 5; ++k) {
    b.now += kPeriodNs;
    b.command({10.0, 20.0, 30.0}, 2 * kPeriodNs, k);
    auto s = b.gw.take_state();
    if (k <= GatewayOptions::kDefaultTpdoMissingPeriods) {
      EXPECT_FALSE(s) << "SYNC " << k << ": published before the timeout although B did not answer";
      b.step();  // 10 ms: still within the timeout
      EXPECT_FALSE(b.gw.take_state());
      b.now += 500'000'000;
      b.step();
      s = b.gw.take_state();
    }
    ASSERT_TRUE(s) << "SYNC " << k;
    EXPECT_EQ(s->seq, k);
    EXPECT_FALSE(s->complete);
    EXPECT_TRUE(s->status[1] & kStatusNoFeedback);
    EXPECT_FALSE(s->status[0] & kStatusNoFeedback);
  }
  EXPECT_TRUE(b.has(health::kTpdoMissing));
  // vcan1 down: C is not waited for; A answers, B is known missing.
  b.nodes[1]->set_fault(CylinderFault::kSilent, false);
  b.deliver(b.gw.on_link(1, false, b.now));
  b.now += kPeriodNs;
  b.command({10.0, 20.0, 30.0}, 2 * kPeriodNs, 6);
  auto s = b.gw.take_state();
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->status[2] & kStatusNoFeedback);
}

// Without a feedback timeout (the default) a cylinder that has not answered yet, and is neither reported
// without TPDO nor without heartbeat, is waited for.
TEST(Gateway, LockstepWaitsForLateAnswersByDefault) {
  GatewayOptions o = lockstep_options();
  o.heartbeat_timeout_s = 100.0;
  Bench b(o);
  b.nodes[2]->set_fault(CylinderFault::kSilent, true);
  b.now += kPeriodNs;
  b.command({10.0, 20.0, 30.0}, 2 * kPeriodNs, 1);
  b.now += 10'000'000'000;
  b.step();
  EXPECT_FALSE(b.gw.take_state());
}

// Send drops (ENOBUFS) and lost control periods are WARNINGs with their counts, at most once per
// health_repeat_s per subject; the suppressed ones are counted in the next one.
TEST(Gateway, ReportsTxDropsAndMissedPeriodsRateLimited) {
  Gateway gw(two_buses(), GatewayOptions{});
  gw.take_health();
  TxStats totals;
  totals.sent = 100;
  totals.dropped_enobufs = 3;
  const TransportError err{1, 105, "CAN interface vcan1: sent 7 of 10 frames: No buffer space available"};
  gw.on_tx_dropped(err, 3, totals, 0);
  gw.on_tx_dropped(err, 2, totals, 500'000'000);  // within a second: suppressed
  gw.on_tx_dropped(err, 0, totals, 600'000'000);  // nothing dropped: nothing to say
  gw.on_missed_periods(2, 2, 25'000'000, 0);
  gw.on_missed_periods(0, 2, 1'000'000, 100'000'000);
  auto h = gw.take_health();
  ASSERT_EQ(h.size(), 2u);
  EXPECT_EQ(h[0].code, health::kTxDropped);
  EXPECT_EQ(h[0].severity, HealthSeverity::kWarning);
  EXPECT_NE(h[0].text.find("vcan1"), std::string::npos);
  EXPECT_NE(h[0].text.find("3 ENOBUFS"), std::string::npos);
  EXPECT_EQ(h[1].code, health::kPeriodsMissed);
  EXPECT_NE(h[1].text.find("2 control period(s) skipped"), std::string::npos);

  totals.dropped_enobufs = 9;
  gw.on_tx_dropped(err, 4, totals, 1'100'000'000);
  h = gw.take_health();
  ASSERT_EQ(h.size(), 1u);
  EXPECT_NE(h[0].text.find("9 ENOBUFS"), std::string::npos);
  EXPECT_NE(h[0].text.find("1 similar events suppressed"), std::string::npos);
}

// Bus errors are rate-limited per interface and error class: a controller problem within the repeat window of a
// bus-off is reported at once; a second bus-off in that window is suppressed and counted.
TEST(Gateway, BusErrorsOfAnotherClassAreNotSuppressedAsRepeats) {
  Gateway gw(two_buses(), GatewayOptions{});
  gw.take_health();
  auto error_frame = [](uint32_t cls, uint8_t controller) {
    ReceivedFrame rf;
    rf.interface_index = 0;
    rf.frame.error = true;
    rf.frame.id = cls;
    rf.frame.dlc = 8;
    rf.frame.data[1] = controller;
    return rf;
  };
  gw.on_frame(error_frame(0x40, 0), 0);                    // CAN_ERR_BUSOFF
  gw.on_frame(error_frame(0x40, 0), 100'000'000);          // the same again within a second: suppressed
  gw.on_frame(error_frame(0x04 | 0x08, 0x10), 200'000'000);  // CAN_ERR_CRTL (rx passive) | CAN_ERR_PROT
  const auto h = gw.take_health();
  ASSERT_EQ(h.size(), 2u);
  EXPECT_EQ(h[0].code, health::kBusError);
  EXPECT_NE(h[0].text.find("bus-off"), std::string::npos);
  EXPECT_EQ(h[1].code, health::kBusError);
  EXPECT_EQ(h[1].text.find("bus-off"), std::string::npos) << h[1].text;
  EXPECT_NE(h[1].text.find("controller"), std::string::npos) << h[1].text;
}

}  // namespace
}  // namespace hil::can
