#pragma once
// PlantDdsIo: the ports of PlantLoop (plant_sim/plant_loop.hpp) on DDS, for the plant_sim process
// (plant_sim/plant_sim_main.cpp; docs/plant_sim.md). Library hil_plant_dds.
//
// Ports:
//   publish_sensors    plant/sensors (SensorFrame)
//   publish_truth      plant/truth (PlantTruth)
//   publish_health     system/health through hil::dds::Process::publish_health (source "plant_sim", logged)
//   next_force_input   mpc/command (ActuatorCommand, ActuatorSource::kIdeal) or actuators/state
//                      (ActuatorState, kCan; no expiry: valid_until_ns 0)
//   next_fault         system/fault (FaultCommand)
//   stop_requested     hil::dds::Process::stop_requested (SIGINT, SIGTERM)
// Lifecycle: constructed on the process's participant after model/info is published; await_peers() before
// PlantLoop::run (both modes start the clock only once the loop is complete); flush() before the end.
#include <chrono>
#include <memory>

#include "idl/dds.hpp"
#include "idl/process_startup.hpp"
#include "plant_sim/plant_loop.hpp"

namespace hil::plant {

class PlantDdsIo final : public PlantIo {
 public:
  PlantDdsIo(hil::dds::Process& process, ActuatorSource source);

  void publish_sensors(const hil::msg::SensorFrame& frame) override { sensors_.write(frame); }
  void publish_truth(const hil::msg::PlantTruth& truth) override { truth_.write(truth); }
  void publish_health(const hil::msg::HealthEvent& event) override { process_.publish_health(event); }
  bool next_force_input(ForceInput& input, std::chrono::nanoseconds timeout) override;
  bool next_fault(hil::msg::FaultCommand& command) override { return faults_.take(command); }
  bool stop_requested() override { return process_.stop_requested(); }

  // The start-up wait, up to peers.timeout_s for every peer at once; a stop signal ends it (kStopped).
  // Lockstep cannot run without its peers: after the timeout a FATAL kHealthStartupTimeout and kPeersMissing
  // (exit 5 for main). Real time starts anyway (kGo) after a WARNING kHealthStartupTimeout, and with
  // timeout_s 0 does not wait at all.
  enum class Start { kGo, kPeersMissing, kStopped };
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
};

}  // namespace hil::plant
