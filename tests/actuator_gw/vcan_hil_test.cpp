// HIL tests on a real SocketCAN vcan: the real actuator_gw and cylinder_sim processes, candump and cansend
// from can-utils, and this test as a small mpc stand-in publishing ActuatorCommand over DDS.
//
// Needs vcan0 and vcan1: ctest runs it through deploy/vcan-run (natively where the kernel has vcan, else
// inside user-mode-linux). Run by hand: deploy/vcan-run build/bin/vcan_hil_test
// The closed loop with plant_sim and mpc is not part of this file.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/gateway.hpp"
#include "actuator_gw/health_codes.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/dds.hpp"
#include "tests/support/can_log.hpp"
#include "tests/support/child_process.hpp"

namespace {

using namespace std::chrono_literals;
using hil::test::ChildProcess;

constexpr uint64_t kPeriodNs = 10'000'000;
constexpr double kForceMaxC3_N = 50000.0;  // tests/actuator_gw/two_cylinders.toml

std::string config_path() { return hil::test::source_dir() + "/tests/actuator_gw/two_cylinders.toml"; }

using hil::test::LoggedFrame;
using hil::test::parse_candump_log;
using hil::test::tool;
using hil::test::vcan_present;

class VcanHil : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!vcan_present()) GTEST_SKIP() << "no vcan0: run under deploy/vcan-run";
    domain_ = hil::test::unique_domain_id();
    env_ = {{"HIL_DOMAIN_ID", std::to_string(domain_)}};
    ::setenv("HIL_DOMAIN_ID", std::to_string(domain_).c_str(), 1);
    // Children first, while this process is small: fork() of a process with a DDS participant is slow in
    // user-mode-linux. candump records both buses for the whole test.
    log_ = "/tmp/vcan_hil_candump_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".log";
    dump_ = std::make_unique<ChildProcess>(std::vector<std::string>{tool("candump"), "-D", "-L", "vcan0", "vcan1"},
                                           std::map<std::string, std::string>{}, log_);
    const std::string bin = hil::test::bin_dir();
    sim_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{bin + "/cylinder_sim", "--config", config_path()}, env_);
    gw_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{bin + "/actuator_gw", "--config", config_path(), "--heartbeat-timeout-s", "1.0"},
        env_);
    participant_ = std::make_unique<hil::dds::Participant>("vcan_hil_test");
    commands_ = std::make_unique<hil::dds::Writer<hil::msg::ActuatorCommand>>(*participant_, hil::dds::topics::kCommand);
    health_ = std::make_unique<hil::dds::Reader<hil::msg::HealthEvent>>(*participant_, hil::dds::topics::kHealth);
    cylinder_health_ =
        std::make_unique<hil::dds::Reader<hil::msg::HealthEvent>>(*participant_, hil::dds::topics::kActuatorHealth);
    states_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorState>>(*participant_, hil::dds::topics::kActuatorState);
    faults_ = std::make_unique<hil::dds::Writer<hil::msg::FaultCommand>>(*participant_, hil::dds::topics::kFault);
    ASSERT_TRUE(commands_->wait_for_readers(1, 30s)) << gw_->output();
    ASSERT_TRUE(states_->wait_for_writers(1, 30s)) << gw_->output();
    ASSERT_TRUE(faults_->wait_for_readers(1, 30s)) << sim_->output();
    ASSERT_TRUE(health_->wait_for_writers(2, 30s)) << sim_->output();
    // Let the nodes boot and be started (NMT) by the gateway.
    run_for(500ms, false);
  }
  void TearDown() override {
    if (gw_) gw_->signal(SIGTERM);
    if (sim_) sim_->signal(SIGTERM);
    if (gw_) gw_->wait(5s);
    if (sim_) sim_->wait(5s);
    if (dump_) stop(dump_);
    if (HasFailure() && gw_) std::cerr << "--- actuator_gw:\n" << gw_->output() << "--- cylinder_sim:\n" << sim_->output();
    if (!log_.empty()) std::remove(log_.c_str());
  }
  // Every frame candump has seen since the test began (stops candump).
  std::vector<LoggedFrame> frames_since(int64_t stamp_ns) {
    std::this_thread::sleep_for(100ms);
    stop(dump_);
    std::vector<LoggedFrame> out;
    for (const auto& f : parse_candump_log(log_))
      if (f.stamp_ns >= stamp_ns) out.push_back(f);
    return out;
  }
  static int64_t realtime_ns() { return hil::can::SocketCanTransport::realtime_now_ns(); }

  // Publishes `forces` every control period while `publish` is set and collects health and state.
  void run_for(std::chrono::milliseconds duration, bool publish) {
    const auto end = std::chrono::steady_clock::now() + duration;
    auto next = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() < end) {
      if (publish && std::chrono::steady_clock::now() >= next) {
        hil::msg::ActuatorCommand c;
        // Simulation time follows the wall clock, as a real-time mpc's does.
        stamp_ns_ = static_cast<uint64_t>(
            std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start_).count());
        c.stamp_ns(stamp_ns_);
        c.seq(++seq_);
        c.force_N(forces_);
        c.valid_until_ns(stamp_ns_ + valid_for_ns_);
        commands_->write(c);
        next += std::chrono::nanoseconds(kPeriodNs);
      }
      hil::msg::HealthEvent e;
      while (health_->take(e)) events_.push_back(e);
      while (cylinder_health_->take(e)) cylinder_events_.push_back(e);
      hil::msg::ActuatorState s;
      while (states_->take(s)) last_state_ = s, ++state_count_;
      std::this_thread::sleep_for(1ms);
    }
  }
  // Like run_for, until `done` holds (checked every few ms) or `timeout` passes; returns done().
  // Progress conditions instead of fixed durations: user-mode-linux on a loaded machine is slow.
  template <class Predicate>
  bool run_until(Predicate done, bool publish, std::chrono::seconds timeout = 60s) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (!done() && std::chrono::steady_clock::now() < end) run_for(20ms, publish);
    return done();
  }
  bool settled() const {
    if (last_state_.force_N().size() != forces_.size()) return false;
    for (std::size_t i = 0; i < forces_.size(); ++i) {
      const double limit = i == 2 ? kForceMaxC3_N : 100000.0;
      if (std::abs(last_state_.force_N()[i] - std::clamp(forces_[i], -limit, limit)) > 1.0) return false;
    }
    return true;
  }
  bool all_in(hil::can::DeviceState state) const {
    if (last_state_.status().size() != forces_.size()) return false;
    for (uint8_t s : last_state_.status())
      if ((s & 0x07) != static_cast<uint8_t>(state)) return false;
    return true;
  }
  int count(uint32_t code, const std::string& source = "actuator_gw") const {
    int n = 0;
    for (const auto& e : events_)
      if (e.code() == code && e.source() == source) ++n;
    return n;
  }
  bool heartbeat_lost_on_actuator_health() const {
    for (const auto& e : cylinder_events_)
      if (e.code() == hil::can::health::kHeartbeatLost && e.actuators() == std::vector<std::string>{"C3"}) return true;
    return false;
  }
  std::string all_events() const {
    std::ostringstream s;
    for (const auto& e : events_) s << e.source() << " [" << e.code() << "] " << e.text() << "\n";
    return s.str();
  }
  static void cansend(const std::string& iface, const std::string& frame) {
    ASSERT_EQ(std::system((tool("cansend") + " " + iface + " " + frame).c_str()), 0) << frame;
  }
  static void stop(std::unique_ptr<ChildProcess>& p) {
    if (!p->running()) return;
    p->signal(SIGINT);  // candump flushes and exits on SIGINT
    if (p->wait(30s) < 0) ADD_FAILURE() << "candump did not exit on SIGINT";
  }

  int domain_ = 0;
  std::map<std::string, std::string> env_;
  std::unique_ptr<hil::dds::Participant> participant_;
  std::unique_ptr<hil::dds::Writer<hil::msg::ActuatorCommand>> commands_;
  std::unique_ptr<hil::dds::Reader<hil::msg::HealthEvent>> health_;
  std::unique_ptr<hil::dds::Reader<hil::msg::HealthEvent>> cylinder_health_;  // actuators/health
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorState>> states_;
  std::unique_ptr<hil::dds::Writer<hil::msg::FaultCommand>> faults_;
  std::unique_ptr<ChildProcess> dump_, sim_, gw_;
  std::string log_;
  std::vector<double> forces_{1000.0, -2000.0, 3000.0};
  uint64_t valid_for_ns_ = 50 * kPeriodNs;  // generous: user-mode-linux stalls under load
  uint64_t stamp_ns_ = 0;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  uint64_t seq_ = 0;
  std::vector<hil::msg::HealthEvent> events_;
  std::vector<hil::msg::HealthEvent> cylinder_events_;
  hil::msg::ActuatorState last_state_;
  int state_count_ = 0;
};

TEST_F(VcanHil, CandumpSeesTheGatewayFramesAndTheyDecodeAsDocumented) {
  const int64_t t0 = realtime_ns();
  ASSERT_TRUE(run_until([&] { return settled() && state_count_ >= 30 && count(hil::can::health::kBusLoad) >= 1; },
                        true))
      << all_events();
  const auto frames = frames_since(t0);
  ASSERT_GT(frames.size(), 30u) << dump_->output();
  int rpdo1 = 0, rpdo2 = 0, syncs = 0, tpdo1 = 0, heartbeats = 0;
  double last_tpdo1_force = 0.0;
  for (const auto& f : frames) {
    const hil::can::DecodeResult r = hil::can::decode(f.frame);
    ASSERT_TRUE(r.ok()) << f.interface << " " << hil::can::describe(f.frame) << ": " << r.reason;
    if (const auto* p = std::get_if<hil::can::Rpdo>(&*r.message)) {
      EXPECT_TRUE(p->control.enable);
      if (!p->control.hold && p->node_id == 1) { ++rpdo1; EXPECT_EQ(p->force_setpoint_N, 1000); }
      if (!p->control.hold && p->node_id == 2) { ++rpdo2; EXPECT_EQ(p->force_setpoint_N, -2000); }
      if (p->node_id == 3) {
        EXPECT_EQ(f.interface, "vcan1");
      }
    } else if (std::holds_alternative<hil::can::Sync>(*r.message)) {
      ++syncs;
    } else if (const auto* t = std::get_if<hil::can::Tpdo>(&*r.message)) {
      if (t->node_id == 1) { ++tpdo1; last_tpdo1_force = t->force_N; }
    } else if (std::holds_alternative<hil::can::Heartbeat>(*r.message)) {
      ++heartbeats;
    }
  }
  EXPECT_GE(rpdo1, 5);
  EXPECT_GE(rpdo2, 5);
  EXPECT_GE(syncs, 10);  // both interfaces
  EXPECT_GE(tpdo1, 5);
  EXPECT_GE(heartbeats, 2);
  EXPECT_NEAR(last_tpdo1_force, 1000.0, 1.0);
  // actuators/state carries what the cylinders report.
  ASSERT_EQ(last_state_.force_N().size(), 3u);
  EXPECT_NEAR(last_state_.force_N()[0], 1000.0, 1.0);
  EXPECT_NEAR(last_state_.force_N()[1], -2000.0, 1.0);
  EXPECT_EQ(last_state_.status()[2] & 0x07, static_cast<uint8_t>(hil::can::DeviceState::kActive));
  EXPECT_GE(count(hil::can::health::kBusLoad), 1) << all_events();
}

TEST_F(VcanHil, MalformedAndForeignFramesYieldHealthEventsAndChangeNothing) {
  ASSERT_TRUE(run_until([&] { return settled(); }, true)) << all_events();
  cansend("vcan0", "181#0102");                  // TPDO1 with DLC 2
  cansend("vcan0", "123#11");                    // not in the protocol
  cansend("vcan0", "1AA#0100E80300000000");      // TPDO1 of node 42, not configured
  cansend("vcan0", "201#0100FFFFFF7F");          // RPDO1 to node 1 beyond its force limit: the node rejects it
  run_until([&] {
    return count(hil::can::health::kMalformedFrame) >= 1 && count(hil::can::health::kForeignFrame) >= 1 &&
           count(hil::can::health::kEmergency) >= 1;
  }, true);
  const int states_before = state_count_;
  run_until([&] { return state_count_ >= states_before + 10; }, true);
  EXPECT_GE(count(hil::can::health::kMalformedFrame), 1) << all_events();
  EXPECT_GE(count(hil::can::health::kForeignFrame), 1) << all_events();
  EXPECT_GE(count(hil::can::health::kEmergency), 1) << all_events();  // the node's EMCY 0xFF03
  EXPECT_NEAR(last_state_.force_N()[0], 1000.0, 1.0);
  EXPECT_NEAR(last_state_.force_N()[1], -2000.0, 1.0);
  EXPECT_EQ(last_state_.status()[0] & 0x07, static_cast<uint8_t>(hil::can::DeviceState::kActive));
}

TEST_F(VcanHil, HoldsTheCylindersWhenCommandsStopAndClampsOutOfLimitForces) {
  forces_ = {500.0, 600.0, 2.0 * kForceMaxC3_N};  // C3 beyond its limit
  const int64_t t0 = realtime_ns();
  ASSERT_TRUE(run_until([&] { return settled() && count(hil::can::health::kCommandClamped) >= 1; }, true))
      << all_events();
  EXPECT_NEAR(last_state_.force_N()[2], kForceMaxC3_N, 1.0);
  // The mpc stops publishing; once valid_until passes the gateway holds every cylinder.
  run_until([&] { return count(hil::can::health::kCommandStale) >= 1 && all_in(hil::can::DeviceState::kHold); },
            false);

  EXPECT_GE(count(hil::can::health::kCommandStale), 1) << all_events();
  for (std::size_t i = 0; i < 3; ++i)
    EXPECT_EQ(last_state_.status()[i] & 0x07, static_cast<uint8_t>(hil::can::DeviceState::kHold)) << i;
  EXPECT_NEAR(last_state_.force_N()[0], 500.0, 1.0);  // HOLD keeps the force it had
  const auto frames = frames_since(t0);
  ASSERT_FALSE(frames.empty()) << "candump log " << log_ << ": " << parse_candump_log(log_).size() << " frames in all, t0 "
                               << t0 << "\n" << dump_->output().substr(0, 2000);
  bool hold_seen = false;
  for (const auto& f : frames) {
    const hil::can::DecodeResult r = hil::can::decode(f.frame);
    ASSERT_TRUE(r.ok()) << r.reason;
    if (const auto* p = std::get_if<hil::can::Rpdo>(&*r.message)) {
      EXPECT_LE(std::abs(p->force_setpoint_N), p->node_id == 3 ? kForceMaxC3_N : 100000.0);
      hold_seen = hold_seen || p->control.hold;
    }
  }
  EXPECT_TRUE(hold_seen);
  // The last RPDO of every node is a hold.
  for (uint8_t node : {1, 2, 3}) {
    for (auto it = frames.rbegin(); it != frames.rend(); ++it) {
      const auto r = hil::can::decode(it->frame);
      const auto* p = std::get_if<hil::can::Rpdo>(&*r.message);
      if (p && p->node_id == node) {
        EXPECT_TRUE(p->control.hold) << int(node);
        break;
      }
    }
  }
}

TEST_F(VcanHil, NoStaleCommandAfterTheInterfaceGoesDownAndUp) {
  valid_for_ns_ = 100'000 * kPeriodNs;  // the old command stays "valid" for a long time
  ASSERT_TRUE(run_until([&] { return settled(); }, true)) << all_events();
  ASSERT_EQ(std::system((tool("ip") + " link set down vcan0").c_str()), 0);
  run_until([&] { return count(hil::can::health::kLinkDown) >= 1; }, false);
  const int64_t t_up = realtime_ns();
  ASSERT_EQ(std::system((tool("ip") + " link set up vcan0").c_str()), 0);
  run_until([&] { return count(hil::can::health::kLinkUp) >= 1; }, false);
  const int states_after_up = state_count_;
  run_until([&] { return state_count_ >= states_after_up + 20; }, false);
  EXPECT_GE(count(hil::can::health::kLinkDown), 1) << all_events();
  EXPECT_GE(count(hil::can::health::kLinkUp), 1) << all_events();
  int rpdos = 0;
  const auto frames = frames_since(t_up);
  for (const auto& f : frames) {
    const auto r = hil::can::decode(f.frame);
    ASSERT_TRUE(r.ok()) << r.reason;
    if (const auto* p = std::get_if<hil::can::Rpdo>(&*r.message); p && f.interface == "vcan0") {
      ++rpdos;
      EXPECT_TRUE(p->control.hold) << "stale command sent after recovery: " << hil::can::describe(f.frame);
    }
  }
  EXPECT_GE(rpdos, 10);
  // A fresh command enables them again.
  run_until([&] { return all_in(hil::can::DeviceState::kActive); }, true);
  EXPECT_EQ(last_state_.status()[0] & 0x07, static_cast<uint8_t>(hil::can::DeviceState::kActive)) << all_events();
}

TEST_F(VcanHil, InjectedCylinderFaultsReachSystemHealth) {
  ASSERT_TRUE(run_until([&] { return settled(); }, true)) << all_events();
  hil::msg::FaultCommand f;
  f.target("C2");
  f.kind("pressure_loss");
  faults_->write(f);
  f.target("C3");
  f.kind("silent");
  faults_->write(f);
  run_until([&] {
    return count(hil::can::health::kFaultInjected, "cylinder_sim") >= 2 && count(hil::can::health::kNodeFault) >= 1 &&
           count(hil::can::health::kEmergency) >= 1 && count(hil::can::health::kHeartbeatLost) >= 1 &&
           heartbeat_lost_on_actuator_health() && last_state_.status().size() == 3 && (last_state_.status()[2] & hil::can::kStatusNodeLost) &&
           (last_state_.status()[1] & 0x07) == static_cast<uint8_t>(hil::can::DeviceState::kFaultDisabled);
  }, true);
  EXPECT_GE(count(hil::can::health::kFaultInjected, "cylinder_sim"), 2) << all_events();
  EXPECT_GE(count(hil::can::health::kNodeFault), 1) << all_events();
  EXPECT_GE(count(hil::can::health::kEmergency), 1) << all_events();
  EXPECT_GE(count(hil::can::health::kHeartbeatLost), 1) << all_events();
  EXPECT_EQ(last_state_.status()[1] & 0x07, static_cast<uint8_t>(hil::can::DeviceState::kFaultDisabled));
  EXPECT_TRUE(last_state_.status()[2] & hil::can::kStatusNodeLost);
  EXPECT_EQ(last_state_.status()[0] & 0x07, static_cast<uint8_t>(hil::can::DeviceState::kActive));
  // The cylinder events (those naming cylinders) are on actuators/health too, the channel the mpc acts on;
  // nothing else is (no bus load, no frame reports).
  EXPECT_TRUE(heartbeat_lost_on_actuator_health()) << all_events();
  for (const auto& e : cylinder_events_) {
    EXPECT_EQ(e.source(), "actuator_gw");
    EXPECT_FALSE(e.actuators().empty()) << "[" << e.code() << "] " << e.text();
  }
}

}  // namespace

// The transport's acceptance filters (CAN_RAW_FILTER): foreign ids never reach the socket, so a flood of them
// neither wakes the loop nor costs a receive; the protocol's ids and error frames still arrive. Two transports
// on vcan0 (no processes): one sends every standard id once, the filtered one receives.
TEST(VcanTransport, AcceptFiltersKeepForeignIdsOffTheSocket) {
  if (!vcan_present()) GTEST_SKIP() << "no vcan0: run under deploy/vcan-run";
  using hil::can::SocketCanTransport;
  SocketCanTransport::Options filtered;
  filtered.accept = hil::can::master_accept_filters();
  SocketCanTransport master({"vcan0"}, filtered);
  SocketCanTransport::Options node_options;
  node_options.accept = hil::can::node_accept_filters({1, 2});
  SocketCanTransport node({"vcan0"}, node_options);
  SocketCanTransport all({"vcan0"});
  SocketCanTransport sender({"vcan0"});
  std::vector<hil::can::CanFrame> frames;
  for (uint32_t id = 0; id <= hil::can::kMaxStandardId; ++id) {
    hil::can::CanFrame f;
    f.id = id;
    f.dlc = 1;
    frames.push_back(f);
  }
  std::vector<uint32_t> got_master, got_node, got_all;
  auto drain = [&] {
    for (const auto& r : master.receive(20'000'000)) got_master.push_back(r.frame.id);
    for (const auto& r : node.receive(0)) got_node.push_back(r.frame.id);
    for (const auto& r : all.receive(0)) got_all.push_back(r.frame.id);
  };
  std::size_t sent = 0;
  for (std::size_t i = 0; i < frames.size(); i += 64) {  // 64 at a time: the receivers drain between batches
    sent += sender.send_batch(0, {frames.begin() + i, frames.begin() + std::min(frames.size(), i + 64)});
    drain();
  }
  for (int k = 0; k < 5; ++k) drain();  // what is still queued
  EXPECT_EQ(sent, frames.size());
  EXPECT_EQ(got_all.size(), frames.size());  // unfiltered: every id
  EXPECT_EQ(got_master.size(), 1u + 128u + 256u + 128u);
  for (const uint32_t id : got_master)
    EXPECT_TRUE(id == 0 || (id >= 0x080 && id <= 0x0FF) || (id >= 0x180 && id <= 0x27F) || (id >= 0x700 && id <= 0x77F))
        << std::hex << id;
  std::sort(got_node.begin(), got_node.end());
  EXPECT_EQ(got_node, (std::vector<uint32_t>{0x000, 0x080, 0x201, 0x202}));
}
