#pragma once
// EstimatorIo over DDS (estimator/estimator_loop.hpp): the estimator process's topics on the participant of a
// hil::dds::Process (idl/process_startup.hpp).
//   in:  plant/sensors (SensorFrame), actuators/state (ActuatorState), mpc/command (ActuatorCommand),
//        model/info (ModelInfo, through hil::dds::ModelInfoWatch)
//   out: estimator/state (StateEstimate), system/health (HealthEvent, through the Process's HealthReporter)
// It never subscribes plant/truth; kSubscribes and kPublishes are what --list-topics prints.
#include <chrono>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "estimator/estimator_loop.hpp"
#include "idl/dds.hpp"
#include "idl/process_startup.hpp"

namespace hil::estimator {

class EstimatorDdsIo final : public EstimatorIo {
 public:
  EstimatorDdsIo(hil::dds::Process& process, hil::dds::ModelExpectation model);

  bool next_sensor_frame(hil::msg::SensorFrame& frame, std::chrono::nanoseconds timeout) override;
  bool next_actuator_state(hil::msg::ActuatorState& state, std::chrono::nanoseconds timeout) override;
  bool next_command(hil::msg::ActuatorCommand& command, std::chrono::nanoseconds timeout) override;
  std::optional<std::string> model_mismatch() override { return model_info_.poll(); }
  void publish_estimate(const hil::msg::StateEstimate& estimate) override { estimates_.write(estimate); }
  void publish_health(const hil::msg::HealthEvent& event) override;
  std::chrono::steady_clock::time_point now() override { return std::chrono::steady_clock::now(); }
  bool stop_requested() override { return process_.stop_requested(); }

  // The estimator/state writer, for the start-up reader wait and the flush at the end.
  const hil::dds::Writer<hil::msg::StateEstimate>& estimates() const { return estimates_; }

  static const std::vector<std::string_view> kSubscribes;
  static const std::vector<std::string_view> kPublishes;

 private:
  hil::dds::Process& process_;
  hil::dds::Reader<hil::msg::SensorFrame> sensors_;
  hil::dds::Reader<hil::msg::ActuatorState> actuators_;
  hil::dds::Reader<hil::msg::ActuatorCommand> commands_;
  hil::dds::Writer<hil::msg::StateEstimate> estimates_;
  hil::dds::ModelInfoWatch model_info_;
};

}  // namespace hil::estimator
