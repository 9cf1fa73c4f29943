#pragma once
// MpcIo over the typed DDS layer (idl/dds.hpp): the mpc process's topics (mpc/mpc_loop.hpp lists them).
#include <atomic>
#include <chrono>
#include <cstddef>
#include <optional>
#include <string>

#include "idl/dds.hpp"
#include "model/ph_model.hpp"
#include "mpc/mpc_loop.hpp"

namespace hil::mpc {

class DdsMpcIo final : public MpcIo {
 public:
  // state_from_truth: states from plant/truth instead of estimator/state. `stop` is set by the signal
  // handler; it must outlive the Io. model/info is compared with `model` (matrix hash and sizes).
  DdsMpcIo(hil::dds::Participant& participant, const hil::model::PhModel& model, bool state_from_truth,
           const std::atomic<bool>& stop);

  std::optional<std::string> model_info_mismatch() override;
  bool next_actuator_state(hil::msg::ActuatorState& state) override { return actuator_state_.take(state); }
  bool next_actuator_health(hil::msg::HealthEvent& event) override { return actuator_health_.take(event); }
  bool next_state(hil::msg::StateEstimate& state, std::chrono::milliseconds wait) override;
  void publish_command(const hil::msg::ActuatorCommand& command) override { command_.write(command); }
  void publish_diagnostics(const hil::msg::MpcDiagnostics& d) override { diagnostics_.write(d); }
  void publish_health(const hil::msg::HealthEvent& e) override;  // and its log line
  std::chrono::steady_clock::time_point now() override { return std::chrono::steady_clock::now(); }
  bool stop_requested() override { return stop_.load(); }
  void flush_commands() override { command_.wait_for_acknowledgments(std::chrono::seconds(2)); }

  // For the start-up (kHealthMpcStarted, the wait for mpc/command readers).
  hil::dds::HealthReporter& health() { return health_; }
  const hil::dds::Writer<hil::msg::ActuatorCommand>& command_writer() const { return command_; }

 private:
  const std::atomic<bool>& stop_;
  std::string own_matrix_hash_;
  std::size_t n_state_ = 0, n_actuators_ = 0;
  bool info_checked_ = false;
  std::optional<hil::dds::Reader<hil::msg::StateEstimate>> estimate_;
  std::optional<hil::dds::Reader<hil::msg::PlantTruth>> truth_;
  hil::dds::Reader<hil::msg::ActuatorState> actuator_state_;
  hil::dds::Writer<hil::msg::ActuatorCommand> command_;
  hil::dds::Writer<hil::msg::MpcDiagnostics> diagnostics_;
  hil::dds::Reader<hil::msg::ModelInfo> info_;
  hil::dds::HealthReporter health_;
  // Cylinder health from actuator_gw (actuators/health; system/health takes no cylinder out).
  hil::dds::Reader<hil::msg::HealthEvent> actuator_health_;
};

}  // namespace hil::mpc
