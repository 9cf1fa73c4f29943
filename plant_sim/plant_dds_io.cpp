#include "plant_sim/plant_dds_io.hpp"

#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>

#include "idl/actuator_status.hpp"
#include "idl/sample_checks.hpp"

#include <spdlog/spdlog.h>

namespace hil::plant {

PlantDdsIo::PlantDdsIo(hil::dds::Process& process, ActuatorSource source, std::vector<std::string> actuator_names,
                       std::chrono::nanoseconds gateway_timeout, bool watch_commands, TimeMode mode)
    : process_(process), sensors_(process.participant(), hil::dds::topics::kSensors),
      truth_(process.participant(), hil::dds::topics::kTruth), faults_(process.participant(), hil::dds::topics::kFault),
      names_(std::move(actuator_names)), n_actuators_(names_.size()),
      merger_(n_actuators_, gateway_timeout.count(),
              mode == TimeMode::kRealTime ? hil::dds::PartialStateMerge::By::kCylinder
                                          : hil::dds::PartialStateMerge::By::kStamp) {
  if (source == ActuatorSource::kIdeal)
    commands_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorCommand>>(process.participant(),
                                                                            hil::dds::topics::kCommand);
  else
    states_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorState>>(process.participant(),
                                                                        hil::dds::topics::kActuatorState);
  if (states_ && watch_commands)
    watched_commands_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorCommand>>(process.participant(),
                                                                                    hil::dds::topics::kCommand);
}

bool PlantDdsIo::command_seen() {
  hil::msg::ActuatorCommand c;
  if (!command_seen_ && watched_commands_ && watched_commands_->take(c, std::chrono::nanoseconds(0)))
    command_seen_ = true;
  return command_seen_;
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
  const auto to_input = [&in](const hil::msg::ActuatorState& s) {
    in.stamp_ns = s.stamp_ns();
    in.seq = s.seq();
    in.valid_until_ns = 0;
    in.force_N = s.force_N();
    in.carries_command = std::any_of(s.status().begin(), s.status().end(), [](uint8_t st) {
      return !hil::dds::actuator_status_not_carried(st) &&
             (st & hil::dds::kStatusDeviceStateMask) == hil::dds::kDeviceActive;
    });
    return true;
  };
  const auto now = [] { return std::chrono::steady_clock::now().time_since_epoch(); };
  const auto until = now() + timeout;
  while (true) {
    for (auto& m : merger_.ready(now().count())) merged_.push_back(std::move(m));
    merge_events();
    if (!merged_.empty()) {
      to_input(merged_.front());
      merged_.pop_front();
      return true;
    }
    // Wait for the next sample, at most until the timeout or the merge's next deadline (a partial stamp's, or
    // in real time the next cylinder to go stale).
    auto wait = until - now();
    if (auto d = merger_.next_deadline_ns())
      wait = std::min(wait, std::chrono::nanoseconds(*d) - now());
    hil::msg::ActuatorState s;
    if (!states_->take(s, std::max(wait, std::chrono::nanoseconds(0)))) {
      if (now() >= until) return false;
      continue;  // a partial stamp's deadline: hand it out
    }
    const bool partial = s.status().size() == n_actuators_ &&
                         std::any_of(s.status().begin(), s.status().end(),
                                     [](uint8_t st) { return hil::dds::actuator_status_not_carried(st); });
    if (!partial) return to_input(s);  // one gateway of the whole building: as before
    if (auto why = hil::dds::check_actuator_state(s, n_actuators_)) {
      process_.publish_health(hil::dds::health_event(
          s.stamp_ns(), "plant_sim", hil::msg::SEVERITY_ERROR, kHealthForceRejected,
          fmt::format("actuators/state seq {} (t = {:.3f} s) of one gateway rejected: {}; not applied", s.seq(),
                      static_cast<double>(s.stamp_ns()) * 1e-9, *why)));
      continue;
    }
    merger_.add(s, now().count());
  }
}

void PlantDdsIo::merge_events() {
  for (const auto& e : merger_.take_events()) {
    std::string names;
    for (std::size_t i : e.actuators) names += (names.empty() ? "" : ", ") + names_.at(i);
    const double t = static_cast<double>(e.stamp_ns) * 1e-9;
    using Kind = hil::dds::ActuatorStateMerger::Event::Kind;
    switch (e.kind) {
      case Kind::kConflict:
        process_.publish_health(hil::dds::health_event(
            e.stamp_ns, "plant_sim", hil::msg::SEVERITY_ERROR, kHealthForceRejected,
            fmt::format("actuators/state at t = {:.3f} s: cylinder(s) {} carried by two samples with other values "
                        "(two gateways claim them? check their --interface groups); the first value kept",
                        t, names)));
        break;
      case Kind::kLost:
        process_.publish_health(hil::dds::health_event(
            e.stamp_ns, "plant_sim", hil::msg::SEVERITY_WARNING, kHealthLockstepTimeout,
            fmt::format("actuators/state at t = {:.3f} s: no state of {} cylinder(s) ({}) within the gateway "
                        "timeout (their gateway stopped?): 0 N applied to them; later ticks do not wait for them "
                        "(real time: until a sample carries them again)",
                        t, e.actuators.size(), names)));
        break;
      case Kind::kBack:
        process_.publish_health(hil::dds::health_event(
            e.stamp_ns, "plant_sim", hil::msg::SEVERITY_INFO, kHealthCommandResumed,
            fmt::format("actuators/state at t = {:.3f} s carries {} lost cylinder(s) again ({})", t,
                        e.actuators.size(), names)));
        break;
    }
  }
}

PlantDdsIo::Start PlantDdsIo::await_peers(const PlantPeers& peers, TimeMode mode) {
  const bool lockstep = mode == TimeMode::kLockstep;
  if (!lockstep && peers.timeout_s <= 0) return Start::kGo;
  const char* mode_name = lockstep ? "lockstep" : "real time";
  spdlog::info("{}: waiting up to {} s for the peers ({} plant/sensors reader(s), {} plant/truth reader(s), "
               "{} system/fault writer(s), {} {} writer(s))",
               mode_name, peers.timeout_s, peers.sensor_readers, peers.truth_readers, peers.fault_writers,
               std::max(1, peers.force_writers), commands_ ? "mpc/command" : "actuators/state");
  const auto ready = [&] {
    const int force_writers = commands_ ? commands_->matched() : states_->matched();
    return force_writers >= std::max(1, peers.force_writers) && sensors_.matched() >= peers.sensor_readers &&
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
  if (!lockstep) return Start::kGoWithoutPeers;
  flush(std::chrono::seconds(1));
  process_.flush_health(std::chrono::seconds(1));
  return Start::kPeersMissing;
}

void PlantDdsIo::flush(std::chrono::milliseconds timeout) {
  sensors_.wait_for_acknowledgments(timeout);
  truth_.wait_for_acknowledgments(timeout);
}

}  // namespace hil::plant
