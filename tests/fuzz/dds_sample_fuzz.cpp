// Fuzz target: DDS sample decoding and validation (idl/sample_checks.hpp). The first input byte chooses the
// topic type, the rest is the serialized payload (CDR encapsulation header + body) exactly as a DataReader
// hands it to the generated PubSubType. Properties:
//   - decoding arbitrary bytes never crashes, throws, hangs or allocates without bound (fastcdr checks
//     lengths against the payload; SafePubSubType turns fastcdr's exceptions into a rejected payload);
//   - a sample the check accepts really satisfies the contract the processes rely on (sizes, finite values,
//     forces within the limits), verified here independently of the check's code;
//   - an accepted sample survives a serialize/deserialize round trip unchanged and is accepted again.
// The context is the paper tower's: 304 states, 28 actuators of 100 kN, 72 sensors.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <fastdds/rtps/common/SerializedPayload.h>

#include "idl/hil_typesPubSubTypes.h"
#include "idl/safe_type.hpp"
#include "idl/sample_checks.hpp"

namespace {
constexpr std::size_t kStates = 304, kActuators = 28, kSensors = 72;
const std::vector<double> kForceMax(kActuators, 1e5);

[[noreturn]] void violated(const char* what) {
  std::fprintf(stderr, "dds sample fuzz property violated: %s\n", what);
  std::abort();
}

bool all_finite(const std::vector<double>& v) {
  for (double d : v)
    if (!std::isfinite(d)) return false;
  return true;
}

// Decode, check, and for an accepted sample verify the contract and the round trip.
template <typename Generated, typename T, typename Check, typename Contract>
void exercise(const uint8_t* data, std::size_t size, Check check, Contract contract) {
  hil::dds::SafePubSubType<Generated> type;  // what the typed layer registers (idl/dds.hpp)
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(size));
  if (size) std::memcpy(payload.data, data, size);
  payload.length = static_cast<uint32_t>(size);
  T sample;
  if (!type.deserialize(&payload, &sample)) return;
  if (check(sample)) return;  // rejected with a reason: nothing else to hold
  if (!contract(sample)) violated("an accepted sample breaks the contract");
  eprosima::fastrtps::rtps::SerializedPayload_t again(type.getSerializedSizeProvider(&sample)());
  if (!type.serialize(&sample, &again)) violated("an accepted sample does not serialize");
  T back;
  if (!type.deserialize(&again, &back)) violated("a serialized sample does not deserialize");
  if (!(back == sample)) {
    // NaN never compares equal; the contract excludes NaN in checked fields, but not in unchecked ones
    // (residual, hamiltonian): the round trip is then compared by bytes.
    eprosima::fastrtps::rtps::SerializedPayload_t twice(type.getSerializedSizeProvider(&back)());
    if (!type.serialize(&back, &twice) || twice.length != again.length ||
        std::memcmp(twice.data, again.data, again.length) != 0)
      violated("the round trip changed an accepted sample");
  }
  if (check(back)) violated("a round-tripped sample is rejected");
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1 || size > 65536) return 0;
  const uint8_t which = data[0] % 6;
  ++data;
  --size;
  using namespace hil::msg;
  using hil::dds::check_actuator_command, hil::dds::check_actuator_state, hil::dds::check_state_estimate;
  using hil::dds::check_sensor_frame, hil::dds::check_model_info, hil::dds::check_fault_command;
  switch (which) {
    case 0:
      exercise<ActuatorCommandPubSubType, ActuatorCommand>(
          data, size, [](const ActuatorCommand& c) { return check_actuator_command(c, kForceMax); },
          [](const ActuatorCommand& c) {
            if (c.force_N().size() != kActuators || !all_finite(c.force_N())) return false;
            for (double f : c.force_N())
              if (std::abs(f) > 1e5) return false;
            // The plan: whole rows, at most kMaxPlanRows, finite and within the limits, a step > 0 with it only.
            const auto& plan = c.plan_force_N();
            if (plan.size() % kActuators != 0 || plan.size() / kActuators > hil::dds::kMaxPlanRows) return false;
            if (!all_finite(plan) || (plan.empty() != (c.plan_step_ns() == 0))) return false;
            for (double f : plan)
              if (std::abs(f) > 1e5) return false;
            // Whatever the fields, the rule of which input is in force names one the command has.
            const auto in = hil::dds::command_input_at(c.stamp_ns(), c.valid_until_ns(), c.plan_step_ns(),
                                                       plan.size() / kActuators, c.valid_until_ns());
            if (!in || *in > plan.size() / kActuators) return false;
            return c.valid_until_ns() >= c.stamp_ns();
          });
      break;
    case 1:
      exercise<ActuatorStatePubSubType, ActuatorState>(
          data, size, [](const ActuatorState& s) { return check_actuator_state(s, kActuators); },
          [](const ActuatorState& s) {
            if (s.force_N().size() != kActuators || s.stroke_m().size() != kActuators || s.status().size() != kActuators)
              return false;
            if (!all_finite(s.force_N()) || !all_finite(s.stroke_m())) return false;
            bool carried = false;
            for (std::size_t i = 0; i < s.status().size(); ++i) {
              const uint8_t st = s.status()[i];
              if ((st & 0x07) > 4 || (st & 0x30)) return false;
              if (!(st & 0x08)) carried = true;
              else if (st != 0x08 || s.force_N()[i] != 0.0 || s.stroke_m()[i] != 0.0) return false;
            }
            return carried;
          });
      break;
    case 2:
      exercise<StateEstimatePubSubType, StateEstimate>(
          data, size, [](const StateEstimate& s) { return check_state_estimate(s, kStates); },
          [](const StateEstimate& s) {
            if (s.x().size() != kStates || !all_finite(s.x())) return false;
            for (double d : s.std_dev())
              if (!(d >= 0 && std::isfinite(d))) return false;
            return s.std_dev().empty() || s.std_dev().size() == kStates;
          });
      break;
    case 3:
      exercise<SensorFramePubSubType, SensorFrame>(
          data, size, [](const SensorFrame& f) { return check_sensor_frame(f, kSensors); },
          [](const SensorFrame& f) {
            if (f.values().size() != kSensors || !(f.valid().empty() || f.valid().size() == kSensors)) return false;
            for (std::size_t i = 0; i < kSensors; ++i)
              if ((f.valid().empty() || f.valid()[i]) && !std::isfinite(f.values()[i])) return false;
            return true;
          });
      break;
    case 4:
      exercise<ModelInfoPubSubType, ModelInfo>(
          data, size, [](const ModelInfo& m) { return check_model_info(m); },
          [](const ModelInfo& m) {
            if (m.n_state() != 2ull * m.n_dof() || m.force_max_N().size() != m.n_actuators()) return false;
            for (double f : m.force_max_N())
              if (!(f > 0 && std::isfinite(f))) return false;
            return m.control_period_s() > 0 && m.sensor_period_s() > 0;
          });
      break;
    default:
      exercise<FaultCommandPubSubType, FaultCommand>(
          data, size, [](const FaultCommand& f) { return check_fault_command(f); },
          [](const FaultCommand& f) {
            for (const std::string* t : {&f.target(), &f.kind()})
              for (char c : *t)
                if (static_cast<unsigned char>(c) < 0x20) return false;
            return !f.target().empty() && !f.kind().empty() && all_finite(f.parameters()) && f.duration_s() >= 0 &&
                   std::isfinite(f.duration_s());
          });
      break;
  }
  return 0;
}
