#include "actuator_gw/device_state_machine.hpp"

namespace hil::can {

std::string_view to_string(TransitionCause c) {
  switch (c) {
    case TransitionCause::kNone: return "none";
    case TransitionCause::kControlWord: return "control word";
    case TransitionCause::kDisableRequested: return "disable requested";
    case TransitionCause::kPressureLoss: return "pressure loss";
    case TransitionCause::kStuck: return "stuck";
    case TransitionCause::kFaultReset: return "fault reset";
    case TransitionCause::kRpdoTimeout: return "RPDO timeout";
    case TransitionCause::kNmt: return "NMT";
    case TransitionCause::kReset: return "reset";
  }
  return "unknown";
}

Transition DeviceStateMachine::go(DeviceState to, TransitionCause cause) {
  Transition t{state_, to, cause};
  state_ = to;
  return t;
}

Transition DeviceStateMachine::apply(const ControlWord& w) {
  if (w.disable) return go(DeviceState::kFaultDisabled, TransitionCause::kDisableRequested);
  if (in_fault_state()) {
    if (w.fault_reset && !fault_present()) return go(DeviceState::kHold, TransitionCause::kFaultReset);
    return {state_, state_, TransitionCause::kNone};
  }
  if (w.hold) return go(DeviceState::kHold, TransitionCause::kControlWord);
  if (w.enable) return go(DeviceState::kActive, TransitionCause::kControlWord);
  return go(DeviceState::kHold, TransitionCause::kControlWord);
}

Transition DeviceStateMachine::set_fault_causes(bool pressure_loss, bool stuck) {
  pressure_loss_ = pressure_loss;
  stuck_ = stuck;
  if (pressure_loss_ && state_ != DeviceState::kFaultDisabled)
    return go(DeviceState::kFaultDisabled, TransitionCause::kPressureLoss);
  if (stuck_ && !in_fault_state()) return go(DeviceState::kFaultHold, TransitionCause::kStuck);
  return {state_, state_, TransitionCause::kNone};
}

Transition DeviceStateMachine::rpdo_timeout() {
  if (state_ == DeviceState::kActive) return go(DeviceState::kHold, TransitionCause::kRpdoTimeout);
  return {state_, state_, TransitionCause::kNone};
}

Transition DeviceStateMachine::nmt_stop() {
  if (state_ == DeviceState::kActive) return go(DeviceState::kHold, TransitionCause::kNmt);
  return {state_, state_, TransitionCause::kNone};
}

Transition DeviceStateMachine::reset() {
  const DeviceState from = state_;
  state_ = DeviceState::kNotReady;
  Transition t = set_fault_causes(pressure_loss_, stuck_);
  t.from = from;
  if (t.cause == TransitionCause::kNone) t.cause = TransitionCause::kReset;
  return t;
}

}  // namespace hil::can
