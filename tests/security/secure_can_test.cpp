// DDS Security down to the bus (docs/security.md): the real actuator_gw and cylinder_sim, secure, on a
// real vcan; sec_peer processes (tests/security/sec_peer.cpp) try to command the cylinders; candump records every frame.
//
//   1. a writer without security (no certificate) publishes mpc/command with a marker force: the gateway
//      rejects the participant in the handshake and reports it (system/health 9002, source actuator_gw);
//   2. a writer with a valid certificate whose permissions do not grant mpc/command (sec_rogue_writer)
//      cannot create its writer and reports that (9001, its own name);
//   3. then an authorised writer (mpc's permissions, sec_mpc_writer) commands another force: it reaches the
//      cylinders, which proves the bus, the gateway and candump were working all along.
// candump must show RPDOs with the authorised force and not one RPDO setpoint frame (hold off) before it,
// nor one with the marker force at any time.
//
// Needs vcan0 and vcan1: ctest runs it through deploy/vcan-run (user-mode-linux where the kernel has no
// SocketCAN). By hand: deploy/vcan-run build/bin/secure_can_test
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/dds.hpp"
#include "tests/support/can_log.hpp"
#include "tests/support/child_process.hpp"

namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;
using hil::test::ChildProcess;

constexpr int32_t kMarkerForce_N = 4321;       // what the unauthorised writers try to command
constexpr int32_t kAuthorisedForce_N = 1234;   // what the authorised writer commands
constexpr double kAttemptDuration_s = 4.0;     // the unauthenticated attempt: several discovery rounds
// The unpermitted peer keeps its health event (transient local) readable this long: the secure handshake
// of a new participant takes seconds in the user-mode guest.
constexpr double kDeniedPeerLinger_s = 30.0;
constexpr int kExitWriterDenied = 3;           // sec_peer.cpp

std::string config_path() { return hil::test::source_dir() + "/tests/actuator_gw/two_cylinders.toml"; }

std::string forces(int32_t f) {
  return std::to_string(f) + "," + std::to_string(-f) + "," + std::to_string(f);
}

class SecureCan : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!hil::test::vcan_present()) GTEST_SKIP() << "no vcan0: run under deploy/vcan-run";
    pki_ = fs::temp_directory_path() / ("hil_secure_can_pki_" + std::to_string(::getpid()));
    fs::remove_all(pki_);
    const std::string make = hil::test::source_dir() + "/deploy/security/make-pki " + pki_.string() +
                             " actuator_gw cylinder_sim sec_mpc_writer sec_actuator_reader sec_rogue_writer >" +
                             pki_.string() + ".log 2>&1";
    ASSERT_EQ(std::system(make.c_str()), 0) << make;
    domain_ = hil::test::unique_domain_id();
    secure_env_ = {{"HIL_DOMAIN_ID", std::to_string(domain_)}, {"HIL_DDS_SECURITY_DIR", pki_.string()}};
    log_ = fs::temp_directory_path() / ("hil_secure_can_" + std::to_string(::getpid()) + ".candump");
    dump_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{hil::test::tool("candump"), "-D", "-L", "vcan0", "vcan1"},
        std::map<std::string, std::string>{}, log_.string());
    const std::string bin = hil::test::bin_dir();
    sim_ = std::make_unique<ChildProcess>(std::vector<std::string>{bin + "/cylinder_sim", "--config", config_path()},
                                          secure_env_);
    gw_ = std::make_unique<ChildProcess>(
        std::vector<std::string>{bin + "/actuator_gw", "--config", config_path(), "--heartbeat-timeout-s", "2.0"},
        secure_env_);
    hil::dds::ParticipantOptions opt;
    opt.domain_id = domain_;
    opt.security_dir = pki_.string();
    participant_ = std::make_unique<hil::dds::Participant>("sec_actuator_reader", opt);
    health_ = std::make_unique<hil::dds::Reader<hil::msg::HealthEvent>>(*participant_, hil::dds::topics::kHealth);
    states_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorState>>(*participant_,
                                                                          hil::dds::topics::kActuatorState);
    ASSERT_TRUE(states_->wait_for_writers(1, 60s)) << gw_->output();
    ASSERT_TRUE(health_->wait_for_writers(2, 60s)) << gw_->output() << sim_->output();
  }
  void TearDown() override {
    for (auto* p : {gw_.get(), sim_.get()})
      if (p) p->signal(SIGTERM);
    for (auto* p : {gw_.get(), sim_.get()})
      if (p) p->wait(10s);
    stop_candump();
    if (HasFailure() && gw_)
      std::cerr << "--- actuator_gw:\n" << gw_->output() << "--- cylinder_sim:\n" << sim_->output() << "--- events:\n"
                << events_text();
    fs::remove(log_);
    fs::remove_all(pki_);
    fs::remove(pki_.string() + ".log");
  }

  // A sec_peer commanding `force` as `name`, with security material `pki` (empty: security off).
  std::unique_ptr<ChildProcess> peer(const std::string& name, const std::string& pki, int32_t force,
                                     double duration_s) const {
    return std::make_unique<ChildProcess>(
        std::vector<std::string>{hil::test::bin_dir() + "/sec_peer", "--name", name, "--duration-s",
                                 std::to_string(duration_s), "--period-ms", "10", "--force-N", forces(force)},
        std::map<std::string, std::string>{{"HIL_DOMAIN_ID", std::to_string(domain_)},
                                           {"HIL_DDS_SECURITY_DIR", pki}});
  }
  // Collects health events until `done` holds or `timeout` passes; returns done().
  template <class Predicate>
  bool collect_until(Predicate done, std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      hil::msg::HealthEvent e;
      while (health_->take(e)) events_.push_back(e);
      hil::msg::ActuatorState s;
      while (states_->take(s)) last_state_ = s;
      if (done()) return true;
      std::this_thread::sleep_for(10ms);
    }
    return done();
  }
  bool has_event(uint32_t code, const std::string& source) const {
    for (const auto& e : events_)
      if (e.code() == code && e.source() == source) return true;
    return false;
  }
  std::string events_text() const {
    std::ostringstream s;
    for (const auto& e : events_) s << e.source() << " [" << e.code() << "] " << e.text() << "\n";
    return s.str();
  }
  void stop_candump() {
    if (!dump_ || !dump_->running()) return;
    std::this_thread::sleep_for(100ms);
    dump_->signal(SIGINT);  // candump flushes and exits on SIGINT
    if (dump_->wait(30s) < 0) ADD_FAILURE() << "candump did not exit on SIGINT";
  }

  fs::path pki_, log_;
  int domain_ = 0;
  std::map<std::string, std::string> secure_env_;
  std::unique_ptr<ChildProcess> dump_, sim_, gw_;
  std::unique_ptr<hil::dds::Participant> participant_;
  std::unique_ptr<hil::dds::Reader<hil::msg::HealthEvent>> health_;
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorState>> states_;
  std::vector<hil::msg::HealthEvent> events_;
  hil::msg::ActuatorState last_state_;
};

TEST_F(SecureCan, OnlyTheAuthorisedWriterReachesTheBusAndEveryAttemptIsReported) {
  // 1. No certificate at all.
  auto unsecured = peer("sec_mpc_writer", "", kMarkerForce_N, kAttemptDuration_s);
  EXPECT_TRUE(collect_until([&] { return has_event(hil::dds::kHealthParticipantRejected, "actuator_gw"); }, 60s))
      << "actuator_gw did not report the unauthenticated participant\n" << events_text() << unsecured->output();
  EXPECT_EQ(unsecured->wait(60s), 0) << unsecured->output();

  // 2. A valid certificate without the permission to publish mpc/command.
  auto unpermitted = peer("sec_rogue_writer", pki_.string(), kMarkerForce_N, kDeniedPeerLinger_s);
  EXPECT_TRUE(collect_until([&] { return has_event(hil::dds::kHealthWriterDenied, "sec_rogue_writer"); }, 60s))
      << events_text() << unpermitted->output();
  EXPECT_EQ(unpermitted->wait(60s), kExitWriterDenied) << unpermitted->output();

  // 3. The authorised writer; its force must reach the cylinders (actuators/state reports it).
  const int64_t authorised_from_ns = hil::can::SocketCanTransport::realtime_now_ns();
  auto authorised = peer("sec_mpc_writer", pki_.string(), kAuthorisedForce_N, 60.0);
  EXPECT_TRUE(collect_until(
      [&] {
        return last_state_.force_N().size() == 3 && std::abs(last_state_.force_N()[0] - kAuthorisedForce_N) < 1.0;
      },
      90s))
      << "the authorised command never reached the cylinders\n" << events_text() << authorised->output();
  // The bus must carry the force for a while before the writer stops: its first state answers the first RPDO
  // or two, and a slow guest (periodic loop late, periods skipped) sent fewer than the five counted below.
  int states_with_force = 0;
  uint64_t last_seq = ~uint64_t{0};
  collect_until(
      [&] {
        if (last_state_.force_N().size() == 3 && std::abs(last_state_.force_N()[0] - kAuthorisedForce_N) < 1.0 &&
            last_state_.seq() != last_seq) {
          last_seq = last_state_.seq();
          ++states_with_force;
        }
        return states_with_force >= 10;
      },
      30s);
  authorised->signal(SIGTERM);
  authorised->wait(10s);
  stop_candump();

  int authorised_rpdos = 0, setpoints_before = 0, marker_rpdos = 0, frames = 0;
  for (const auto& f : hil::test::parse_candump_log(log_.string())) {
    ++frames;
    const hil::can::DecodeResult r = hil::can::decode(f.frame);
    if (!r.ok()) continue;
    const auto* rpdo = std::get_if<hil::can::Rpdo>(&*r.message);
    if (rpdo == nullptr) continue;
    if (std::abs(rpdo->force_setpoint_N) == kMarkerForce_N) ++marker_rpdos;
    if (rpdo->control.hold) continue;
    if (f.stamp_ns < authorised_from_ns) ++setpoints_before;
    if (std::abs(rpdo->force_setpoint_N) == kAuthorisedForce_N) ++authorised_rpdos;
  }
  EXPECT_GT(frames, 20) << "candump recorded almost nothing: was the bus up? " << dump_->output();
  EXPECT_EQ(marker_rpdos, 0) << "a force of an unauthorised writer reached the bus";
  EXPECT_EQ(setpoints_before, 0) << "setpoint RPDOs (hold off) before the authorised writer started";
  EXPECT_GE(authorised_rpdos, 5) << "the authorised force did not reach the bus";
}

}  // namespace
