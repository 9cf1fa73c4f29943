// cylinder_sim's loop (actuator_gw/cylinder_sim_loop.hpp) on a simulated clock and an in-process bus: which
// nodes, the stepping (frames to the nodes of their interface, heartbeats, the SYNC), the faults of
// system/fault (applied, rejected, not ours, cleared by command or after their duration), transport errors.
#include "actuator_gw/cylinder_sim_loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cerrno>
#include <deque>
#include <functional>
#include <stdexcept>

#include "actuator_gw/can_codec.hpp"
#include "idl/json.hpp"

namespace hil::can {
namespace {

CanConfig two_buses() {
  CanConfig c;
  c.source = "test";
  c.control_period_s = 0.02;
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

struct FakeIo final : CylinderSimIo {
  double clock = 100.0;  // monotonic seconds
  std::deque<std::pair<double, FaultRequest>> faults;
  std::vector<HealthReport> health;
  std::vector<std::string> calls;
  std::string started;
  std::function<bool()> stop = [] { return false; };

  std::optional<FaultRequest> next_fault() override {
    if (faults.empty() || faults.front().first > clock) return std::nullopt;
    auto f = faults.front().second;
    faults.pop_front();
    return f;
  }
  void publish_health(const HealthReport& r) override { health.push_back(r); }
  void report_started(const std::string& text) override {
    calls.push_back("started");
    started = text;
  }
  double now_s() override { return clock; }
  bool stop_requested() override { return stop(); }
  std::vector<std::string> texts(uint32_t code) const {
    std::vector<std::string> t;
    for (const auto& h : health)
      if (h.code == code) t.push_back(h.text);
    return t;
  }
};

// Frames "from the gateway" at scripted times; what the nodes send is recorded with the clock.
struct FakeBus final : CanBus {
  FakeBus(FakeIo& io, std::vector<std::string> names) : io(io), names(std::move(names)), tx(this->names.size()),
                                                        txq(this->names.size()) {}
  FakeIo& io;
  std::vector<std::string> names;
  std::deque<std::pair<double, ReceivedFrame>> script;  // in time order
  std::deque<std::pair<double, TransportError>> error_script;
  std::vector<std::pair<double, OutgoingFrame>> sent;
  std::vector<TxStats> tx;
  std::vector<TxQueueInfo> txq;
  int maintained = 0;
  std::function<int(std::size_t)> send_errno = [](std::size_t) { return 0; };

  std::size_t size() const override { return names.size(); }
  const std::string& interface_name(std::size_t i) const override { return names.at(i); }
  std::vector<ReceivedFrame> receive(int64_t timeout_ns, std::vector<TransportError>* errors) override {
    double until = io.clock + 1e-9 * static_cast<double>(timeout_ns);
    if (!script.empty()) until = std::min(until, std::max(io.clock, script.front().first));
    if (!io.faults.empty()) until = std::min(until, std::max(io.clock, io.faults.front().first));
    if (!error_script.empty()) until = std::min(until, std::max(io.clock, error_script.front().first));
    io.clock = until;
    std::vector<ReceivedFrame> out;
    while (!script.empty() && script.front().first <= io.clock) {
      out.push_back(script.front().second);
      script.pop_front();
    }
    while (!error_script.empty() && error_script.front().first <= io.clock) {
      if (errors) errors->push_back(error_script.front().second);
      error_script.pop_front();
    }
    return out;
  }
  std::size_t send_batch(std::size_t i, const std::vector<CanFrame>& frames, TransportError* error) override {
    if (const int e = send_errno(i)) {
      tx[i].dropped_other += frames.size();
      if (error) *error = {i, e, names[i] + ": send failed"};
      return 0;
    }
    for (const auto& f : frames) sent.push_back({io.clock, {i, f}});
    tx[i].sent += frames.size();
    return frames.size();
  }
  bool link_up(std::size_t) const override { return true; }
  std::vector<std::size_t> maintain() override {
    ++maintained;
    return {};
  }
  const TxStats& tx_stats(std::size_t i) const override { return tx.at(i); }
  const TxQueueInfo& tx_queue(std::size_t i) const override { return txq.at(i); }
  std::vector<TransportError> take_warnings() override { return {}; }

  void from_gateway(double at_s, std::size_t iface, const CanFrame& f) { script.push_back({at_s, {iface, f, 0}}); }
  // Frames of node `node` (by COB-ID base + node id) on `iface`.
  std::size_t count(std::size_t iface, uint32_t cob_base, uint8_t node, double from_s = 0.0) const {
    return static_cast<std::size_t>(std::count_if(sent.begin(), sent.end(), [&](const auto& s) {
      return s.first >= from_s && s.second.interface_index == iface && s.second.frame.id == cob_base + node;
    }));
  }
};

CanFrame nmt_start_all() { return encode(NmtCommand{NmtCommandSpecifier::kStart, 0}); }
CanFrame sync() { return encode(Sync{}); }
CanFrame rpdo(uint8_t node, int32_t force_N) {
  Rpdo r;
  r.node_id = node;
  r.control.enable = true;
  r.force_setpoint_N = force_N;
  return encode(r);
}

TEST(CylinderSimLoop, TheNodesOfTheSelectedInterfacesWithTheOptionsDynamics) {
  CylinderSimOptions o;
  o.only_interfaces = {"vcan1"};
  o.time_constant_s = 0.03;
  o.stroke_m = 0.25;
  CylinderSimLoop only_c(two_buses(), o);
  EXPECT_EQ(only_c.interfaces(), (std::vector<std::string>{"vcan1"}));
  ASSERT_EQ(only_c.size(), 1u);
  EXPECT_EQ(only_c.node(0).config().name, "C");
  EXPECT_EQ(only_c.node(0).config().node_id, 3);
  EXPECT_EQ(only_c.interface_of(0), 0u);
  EXPECT_EQ(only_c.node(0).config().dynamics.time_constant_s, 0.03);
  EXPECT_EQ(only_c.node(0).config().control_period_s, 0.02) << "the file's period";

  CylinderSimOptions all;
  all.control_period_s = 0.005;
  CylinderSimLoop every(two_buses(), all);
  EXPECT_EQ(every.interfaces(), (std::vector<std::string>{"vcan0", "vcan1"}));
  ASSERT_EQ(every.size(), 3u);
  EXPECT_EQ(every.interface_of(1), 0u);
  EXPECT_EQ(every.interface_of(2), 1u);
  EXPECT_EQ(every.node(1).config().control_period_s, 0.005) << "the option wins";
  EXPECT_EQ(every.node(1).config().dynamics.time_constant_s, 0.0) << "the cylinder's own";
  CanConfig no_period = two_buses();
  no_period.control_period_s.reset();
  EXPECT_EQ(CylinderSimLoop(no_period, {}).node(0).config().control_period_s, CanConfig::kDefaultControlPeriod_s);

  CylinderSimOptions none;
  none.only_interfaces = {"vcan9"};
  EXPECT_THROW(CylinderSimLoop(two_buses(), none), std::invalid_argument);
}

TEST(CylinderSimLoop, EverySyncStepsTheNodesOfItsInterfaceOnly) {
  CylinderSimOptions o;
  o.duration_s = 0.35;
  CylinderSimLoop loop(two_buses(), o);
  FakeIo io;
  FakeBus bus(io, loop.interfaces());
  bus.from_gateway(100.001, 0, nmt_start_all());
  bus.from_gateway(100.001, 1, nmt_start_all());
  bus.from_gateway(100.010, 0, rpdo(1, 500));
  bus.from_gateway(100.010, 0, rpdo(2, -300));
  bus.from_gateway(100.010, 0, sync());
  const auto s = loop.run(bus, io);
  // Power-on: a boot-up heartbeat of every node, sent before "started".
  ASSERT_GE(bus.sent.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(bus.sent[k].first, 100.0) << k;
  EXPECT_EQ(io.calls, (std::vector<std::string>{"started"}));
  EXPECT_EQ(io.started, "cylinder_sim started: 3 cylinders on 2 interface(s)");
  // The SYNC on vcan0 advanced A and B one control period; they answered with TPDO1; C saw none.
  EXPECT_EQ(loop.node(0).syncs(), 1u);
  EXPECT_EQ(loop.node(1).syncs(), 1u);
  EXPECT_EQ(loop.node(2).syncs(), 0u);
  EXPECT_EQ(bus.count(0, kCobTpdo1Base, 1), 1u);
  EXPECT_EQ(bus.count(0, kCobTpdo1Base, 2), 1u);
  EXPECT_EQ(bus.count(1, kCobTpdo1Base, 3), 0u);
  EXPECT_EQ(loop.node(0).active_setpoint_N(), 500.0);
  EXPECT_EQ(loop.node(1).active_setpoint_N(), -300.0);
  // Heartbeats every 100 ms of the clock given to poll(), on the node's own interface.
  EXPECT_EQ(bus.count(1, kCobHeartbeatBase, 3), 4u) << "boot-up + 100.1, 100.2, 100.3 s";
  EXPECT_EQ(bus.count(0, kCobHeartbeatBase, 3), 0u);
  EXPECT_EQ(s.frames_received, 5u);
  EXPECT_EQ(s.frames_sent, bus.sent.size());
  EXPECT_EQ(s.health_events, 1u) << "\"started\" only";
  const auto j = hil::Json::parse(s.to_json());
  EXPECT_EQ(j["cylinders"], 3);
  EXPECT_EQ(j["interfaces"], 2);
  EXPECT_EQ(j["frames_received"], 5);
}

TEST(CylinderSimLoop, FaultsAreAppliedReportedAndClearedByCommandOrAfterTheirDuration) {
  CylinderSimOptions o;
  o.duration_s = 0.5;
  CylinderSimLoop loop(two_buses(), o);
  FakeIo io;
  FakeBus bus(io, loop.interfaces());
  io.faults = {
      {100.05, {"A", "stuck", 0.1}},
      {100.06, {"cylinder_sim", "jammed", 0.0}},
      {100.07, {"plant_sim", "sensor_bias", 0.0}},  // another process's: nothing to say
      {100.08, {"cylinder_sim/C", "silent", 0.0}},
      {100.09, {"B", "pressure_loss", 0.2}},  // would clear itself at 100.29 s
      {100.12, {"B", "clear", 0.0}},  // also ends B's pending automatic clear
      {100.30, {"C", "clear", 0.0}},
  };
  const auto s = loop.run(bus, io);
  EXPECT_EQ(io.texts(health::kFaultInjected),
            (std::vector<std::string>{"A: fault stuck for 0.100000 s", "C: fault silent", "B: fault pressure_loss for 0.200000 s"}));
  EXPECT_EQ(io.texts(health::kFaultCommandRejected),
            (std::vector<std::string>{"fault kind 'jammed' unknown (stuck, pressure_loss, silent, clear); ignored"}));
  EXPECT_EQ(io.texts(health::kFaultCleared),
            (std::vector<std::string>{"B: fault clear", "A: fault duration over, cleared", "C: fault clear"}));
  for (const auto& h : io.health)
    EXPECT_EQ(h.severity, h.code == health::kFaultCleared ? HealthSeverity::kInfo : HealthSeverity::kWarning) << h.text;
  // C was silent from 100.08 to 100.30 s: no heartbeat in between, heartbeats again after the clear.
  EXPECT_EQ(bus.count(1, kCobHeartbeatBase, 3, 100.081) - bus.count(1, kCobHeartbeatBase, 3, 100.30), 0u);
  EXPECT_GT(bus.count(1, kCobHeartbeatBase, 3, 100.30), 0u);
  EXPECT_FALSE(loop.node(2).silent());
  EXPECT_EQ(s.faults_injected, 3u);
  EXPECT_EQ(s.faults_cleared, 3u);
  EXPECT_EQ(s.fault_commands_rejected, 1u);
  EXPECT_EQ(s.health_events, io.health.size() + 1);
}

TEST(CylinderSimLoop, TransportErrorsMaintainTheBusAndUnsentFramesAreCounted) {
  CylinderSimOptions o;
  o.duration_s = 0.05;
  CylinderSimLoop loop(two_buses(), o);
  FakeIo io;
  FakeBus bus(io, loop.interfaces());
  bus.error_script.push_back({100.02, {0, ENETDOWN, "vcan0: Network is down"}});
  bus.send_errno = [](std::size_t i) { return i == 1 ? ENOBUFS : 0; };
  const auto s = loop.run(bus, io);
  EXPECT_EQ(bus.maintained, 1);
  EXPECT_EQ(s.frames_dropped, bus.tx[1].dropped());
  EXPECT_EQ(s.frames_dropped, 1u) << "C's boot-up heartbeat";
  EXPECT_THROW(loop.run(*std::make_unique<FakeBus>(io, std::vector<std::string>{"vcan0"}), io), std::invalid_argument)
      << "the bus must be opened on interfaces()";
}

TEST(CylinderSimLoop, AStopEndsTheRun) {
  CylinderSimLoop loop(two_buses(), {});
  FakeIo io;
  FakeBus bus(io, loop.interfaces());
  int polls = 0;
  io.stop = [&] { return ++polls > 3; };
  const auto s = loop.run(bus, io);
  EXPECT_EQ(s.cylinders, 3u);
  EXPECT_LT(io.clock, 100.1);
}

}  // namespace
}  // namespace hil::can
