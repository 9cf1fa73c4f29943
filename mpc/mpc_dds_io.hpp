#pragma once
// MpcIo over the typed DDS layer (idl/dds.hpp) in a process of the loop (idl/process_startup.hpp): the mpc
// process's topics (mpc/mpc_loop.hpp lists them). The model/info port is the process's ModelInfoWatch, the
// health port the process's HealthReporter (which logs each event), the stop port its signal flag.
#include <chrono>
#include <optional>
#include <string>

#include "idl/dds.hpp"
#include "idl/process_startup.hpp"
#include "model/ph_model.hpp"
#include "mpc/mpc_loop.hpp"

namespace hil::mpc {

class DdsMpcIo final : public MpcIo {
 public:
  // state_from_truth: states from plant/truth instead of estimator/state. model/info is compared with
  // `model` (matrix hash and sizes). The process must outlive the Io.
  DdsMpcIo(hil::dds::Process& process, const hil::model::PhModel& model, bool state_from_truth);

  std::optional<std::string> model_info_mismatch() override { return model_info_.poll(); }
  bool next_actuator_state(hil::msg::ActuatorState& state) override { return actuator_state_.take(state); }
  bool next_actuator_health(hil::msg::HealthEvent& event) override { return actuator_health_.take(event); }
  bool next_state(hil::msg::StateEstimate& state, std::chrono::milliseconds wait) override;
  void publish_command(const hil::msg::ActuatorCommand& command) override { command_.write(command); }
  void publish_diagnostics(const hil::msg::MpcDiagnostics& d) override { diagnostics_.write(d); }
  void publish_health(const hil::msg::HealthEvent& e) override;
  std::chrono::steady_clock::time_point now() override { return std::chrono::steady_clock::now(); }
  bool stop_requested() override { return process_.stop_requested(); }
  void flush_commands() override { command_.wait_for_acknowledgments(std::chrono::seconds(2)); }

  // For the start-up wait for mpc/command readers.
  const hil::dds::Writer<hil::msg::ActuatorCommand>& command_writer() const { return command_; }

 private:
  hil::dds::Process& process_;
  std::optional<hil::dds::Reader<hil::msg::StateEstimate>> estimate_;
  std::optional<hil::dds::Reader<hil::msg::PlantTruth>> truth_;
  hil::dds::Reader<hil::msg::ActuatorState> actuator_state_;
  hil::dds::Writer<hil::msg::ActuatorCommand> command_;
  hil::dds::Writer<hil::msg::MpcDiagnostics> diagnostics_;
  hil::dds::ModelInfoWatch model_info_;
  // Cylinder health from actuator_gw (actuators/health; system/health takes no cylinder out).
  hil::dds::Reader<hil::msg::HealthEvent> actuator_health_;
};

}  // namespace hil::mpc
