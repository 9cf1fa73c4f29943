#include "plant_sim/plant_dds_io.hpp"

#include <cstdint>

#include <spdlog/spdlog.h>

namespace hil::plant {

PlantDdsIo::PlantDdsIo(hil::dds::Process& process, ActuatorSource source)
    : process_(process), sensors_(process.participant(), hil::dds::topics::kSensors),
      truth_(process.participant(), hil::dds::topics::kTruth), faults_(process.participant(), hil::dds::topics::kFault) {
  if (source == ActuatorSource::kIdeal)
    commands_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorCommand>>(process.participant(),
                                                                            hil::dds::topics::kCommand);
  else
    states_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorState>>(process.participant(),
                                                                        hil::dds::topics::kActuatorState);
}

bool PlantDdsIo::next_force_input(ForceInput& in, std::chrono::nanoseconds timeout) {
  if (commands_) {
    hil::msg::ActuatorCommand c;
    if (!commands_->take(c, timeout)) return false;
    in.stamp_ns = c.stamp_ns();
    in.seq = c.seq();
    in.valid_until_ns = c.valid_until_ns();
    in.force_N = c.force_N();
    return true;
  }
  hil::msg::ActuatorState s;
  if (!states_->take(s, timeout)) return false;
  in.stamp_ns = s.stamp_ns();
  in.seq = s.seq();
  in.valid_until_ns = 0;
  in.force_N = s.force_N();
  return true;
}

PlantDdsIo::Start PlantDdsIo::await_peers(const PlantPeers& peers, TimeMode mode) {
  const bool lockstep = mode == TimeMode::kLockstep;
  if (!lockstep && peers.timeout_s <= 0) return Start::kGo;
  const char* mode_name = lockstep ? "lockstep" : "real time";
  spdlog::info("{}: waiting up to {} s for the peers ({} plant/sensors reader(s), {} plant/truth reader(s), "
               "{} system/fault writer(s), a {} writer)",
               mode_name, peers.timeout_s, peers.sensor_readers, peers.truth_readers, peers.fault_writers,
               commands_ ? "mpc/command" : "actuators/state");
  const auto ready = [&] {
    const int force_writers = commands_ ? commands_->matched() : states_->matched();
    return force_writers >= 1 && sensors_.matched() >= peers.sensor_readers &&
           truth_.matched() >= peers.truth_readers && faults_.matched() >= peers.fault_writers;
  };
  switch (process_.wait_until(ready, std::chrono::milliseconds(static_cast<int64_t>(peers.timeout_s * 1e3)))) {
    case hil::dds::Process::Wait::kReady:
      return Start::kGo;
    case hil::dds::Process::Wait::kStopped:
      spdlog::info("plant_sim: stopped while waiting for the peers; no tick was run");
      return Start::kStopped;
    case hil::dds::Process::Wait::kTimedOut:
      break;
  }
  process_.publish_health(hil::dds::health_event(
      0, "plant_sim", lockstep ? hil::msg::SEVERITY_FATAL : hil::msg::SEVERITY_WARNING, kHealthStartupTimeout,
      fmt::format("{} start-up: the peers did not match within {:g} s; start the estimator and the mpc (or "
                  "actuator_gw) on the same DDS domain{}",
                  mode_name, peers.timeout_s, lockstep ? "" : "; the real-time clock starts without them")));
  if (!lockstep) return Start::kGo;
  flush(std::chrono::seconds(1));
  process_.flush_health(std::chrono::seconds(1));
  return Start::kPeersMissing;
}

void PlantDdsIo::flush(std::chrono::milliseconds timeout) {
  sensors_.wait_for_acknowledgments(timeout);
  truth_.wait_for_acknowledgments(timeout);
}

}  // namespace hil::plant
