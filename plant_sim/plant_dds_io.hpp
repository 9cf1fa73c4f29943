#pragma once
// PlantDdsIo: the ports of PlantLoop (plant_sim/plant_loop.hpp) on DDS, for the plant_sim process
// (plant_sim/plant_sim_main.cpp; docs/plant_sim.md). Library hil_plant_dds.
//
// Ports:
//   publish_sensors    plant/sensors (SensorFrame)
//   publish_truth      plant/truth (PlantTruth)
//   publish_health     system/health through hil::dds::Process::publish_health (source "plant_sim", logged)
//   next_force_input   mpc/command (ActuatorCommand, ActuatorSource::kIdeal) or actuators/state
//                      (ActuatorState, kCan; no expiry: valid_until_ns 0). Several gateways (actuator_gw
//                      --interface; docs/actuator_gw.md, "Several gateways"): a sample that does not carry
//                      every cylinder goes through an ActuatorStateMerger (idl/actuator_state_merge.hpp) and
//                      the merged state of its stamp is the input once every cylinder not lost is in, or
//                      gateway_timeout after its first part (the missing cylinders at 0 N and lost: a WARNING
//                      kHealthLockstepTimeout naming them; later ticks do not wait for them; an INFO
//                      kHealthCommandResumed when they are carried again). A cylinder claimed by two samples
//                      of one stamp with other values: an ERROR kHealthForceRejected, the first value kept.
//                      A partial sample that fails check_actuator_state: an ERROR kHealthForceRejected, dropped.
//                      A sample that carries every cylinder is the input as before (no merge).
//                      In real time (mode kRealTime) the gateways' stamps differ (each its own SYNC's estimate of
//                      the simulation time), so the merge is by cylinder instead (PartialStateMerge::By::kCylinder,
//                      NewestActuatorState, the same header): every partial sample makes an input of each cylinder's newest entry at once, and
//                      a cylinder no sample carried for gateway_timeout is lost (0 N, the same WARNING) until
//                      carried again (the same INFO).
//   command_seen       CAN mode with watch_commands: an mpc/command has arrived (the real-time start handshake;
//                      the plant applies actuators/state only)
//   next_fault         system/fault (FaultCommand)
//   stop_requested     hil::dds::Process::stop_requested (SIGINT, SIGTERM)
// Lifecycle: constructed on the process's participant after model/info is published; await_peers() before
// PlantLoop::run (both modes start the clock only once the loop is complete); flush() before the end.
#include <chrono>
#include <cstddef>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "idl/actuator_state_merge.hpp"
#include "idl/dds.hpp"
#include "idl/process_startup.hpp"
#include "plant_sim/plant_loop.hpp"

namespace hil::plant {

class PlantDdsIo final : public PlantIo {
 public:
  // actuator_names (the building's, in input order) and gateway_timeout: the merge of several gateways'
  // partial states (above).
  // watch_commands (CAN mode, the real-time start handshake): also read mpc/command, for command_seen() only.
  PlantDdsIo(hil::dds::Process& process, ActuatorSource source, std::vector<std::string> actuator_names = {},
             std::chrono::nanoseconds gateway_timeout = std::chrono::seconds(1), bool watch_commands = false,
             TimeMode mode = TimeMode::kLockstep);

  void publish_sensors(const hil::msg::SensorFrame& frame) override { sensors_.write(frame); }
  void publish_truth(const hil::msg::PlantTruth& truth) override { truth_.write(truth); }
  void publish_health(const hil::msg::HealthEvent& event) override { process_.publish_health(event); }
  bool next_force_input(ForceInput& input, std::chrono::nanoseconds timeout) override;
  bool next_fault(hil::msg::FaultCommand& command) override { return faults_.take(command); }
  bool stop_requested() override { return process_.stop_requested(); }
  bool command_seen() override;
  std::optional<int64_t> input_clock_delta_min_ns() override {
    return states_ ? states_->min_clock_delta_ns() : commands_ ? commands_->min_clock_delta_ns() : std::nullopt;
  }

  // The start-up wait, up to peers.timeout_s for every peer at once; a stop signal ends it (kStopped).
  // Lockstep cannot run without its peers: after the timeout a FATAL kHealthStartupTimeout and kPeersMissing
  // (exit 5 for main). Real time starts anyway (kGoWithoutPeers) after a WARNING kHealthStartupTimeout, and
  // with timeout_s 0 does not wait at all (kGo).
  enum class Start { kGo, kGoWithoutPeers, kPeersMissing, kStopped };
  Start await_peers(const PlantPeers& peers, TimeMode mode);
  // Waits until the matched readers have every frame and truth sample, at most `timeout` each.
  void flush(std::chrono::milliseconds timeout);

 private:
  hil::dds::Process& process_;
  hil::dds::Writer<hil::msg::SensorFrame> sensors_;
  hil::dds::Writer<hil::msg::PlantTruth> truth_;
  hil::dds::Reader<hil::msg::FaultCommand> faults_;
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorCommand>> commands_;
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorState>> states_;
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorCommand>> watched_commands_;  // watch_commands
  bool command_seen_ = false;
  std::vector<std::string> names_;
  std::size_t n_actuators_ = 0;
  hil::dds::PartialStateMerge merger_;  // by stamp in lockstep, by cylinder in real time
  std::deque<hil::msg::ActuatorState> merged_;  // merged states not handed to the loop yet
  void merge_events();
};

}  // namespace hil::plant
