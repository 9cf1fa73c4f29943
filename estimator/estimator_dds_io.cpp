#include "estimator/estimator_dds_io.hpp"

namespace hil::estimator {

namespace {
// A zero timeout takes without waiting.
template <class T>
bool take(hil::dds::Reader<T>& reader, T& sample, std::chrono::nanoseconds timeout) {
  return timeout.count() > 0 ? reader.take(sample, timeout) : reader.take(sample);
}
}  // namespace

const std::vector<std::string_view> EstimatorDdsIo::kSubscribes = {
    hil::dds::topics::kSensors, hil::dds::topics::kActuatorState, hil::dds::topics::kCommand,
    hil::dds::topics::kModelInfo};
const std::vector<std::string_view> EstimatorDdsIo::kPublishes = {hil::dds::topics::kEstimate,
                                                                  hil::dds::topics::kHealth};

EstimatorDdsIo::EstimatorDdsIo(hil::dds::Process& process, hil::dds::ModelExpectation model)
    : process_(process), sensors_(process.participant(), hil::dds::topics::kSensors),
      actuators_(process.participant(), hil::dds::topics::kActuatorState),
      commands_(process.participant(), hil::dds::topics::kCommand),
      estimates_(process.participant(), hil::dds::topics::kEstimate), model_info_(process, std::move(model)) {}

bool EstimatorDdsIo::next_sensor_frame(hil::msg::SensorFrame& frame, std::chrono::nanoseconds timeout) {
  return take(sensors_, frame, timeout);
}
bool EstimatorDdsIo::next_actuator_state(hil::msg::ActuatorState& state, std::chrono::nanoseconds timeout) {
  return take(actuators_, state, timeout);
}
bool EstimatorDdsIo::next_command(hil::msg::ActuatorCommand& command, std::chrono::nanoseconds timeout) {
  return take(commands_, command, timeout);
}

void EstimatorDdsIo::publish_health(const hil::msg::HealthEvent& event) {
  process_.health().report(event.stamp_ns(), event.severity(), event.code(), event.text(), event.actuators());
}

}  // namespace hil::estimator
