#pragma once
// The CiA 408-style device state machine of one cylinder, as a pure value type (no time, no I/O).
//
// States (DeviceState in can_codec.hpp): NOT_READY, ACTIVE, HOLD, FAULT_HOLD, FAULT_DISABLED.
//
//   event                                   from                         to
//   control word disable = 1                any                          FAULT_DISABLED (requested fail-safe)
//   fault cause pressure loss present       any                          FAULT_DISABLED
//   fault cause stuck present               any but FAULT_DISABLED       FAULT_HOLD
//   control word fault_reset = 1, no cause  FAULT_HOLD, FAULT_DISABLED   HOLD
//   control word hold = 1                   NOT_READY, ACTIVE, HOLD      HOLD
//   control word enable = 1, hold = 0       NOT_READY, HOLD              ACTIVE
//   control word enable = 0, hold = 0       NOT_READY, ACTIVE            HOLD
//   RPDO timeout (node-side watchdog)       ACTIVE                       HOLD
//   NMT stop / enter pre-operational        ACTIVE                       HOLD
//   NMT reset node                          any                          NOT_READY (then faults re-applied)
//
// Fault states ignore every control word except fault_reset (and disable). Each call returns the
// transition it made (from == to when nothing changed), so that the caller can send an EMCY or log it.
#include <string_view>

#include "actuator_gw/can_codec.hpp"

namespace hil::can {

enum class TransitionCause : uint8_t {
  kNone,
  kControlWord,
  kDisableRequested,
  kPressureLoss,
  kStuck,
  kFaultReset,
  kRpdoTimeout,
  kNmt,
  kReset,
};
std::string_view to_string(TransitionCause cause);

struct Transition {
  DeviceState from = DeviceState::kNotReady;
  DeviceState to = DeviceState::kNotReady;
  TransitionCause cause = TransitionCause::kNone;
  bool changed() const { return from != to; }
};

class DeviceStateMachine final {
 public:
  DeviceState state() const { return state_; }
  bool pressure_loss() const { return pressure_loss_; }
  bool stuck() const { return stuck_; }
  bool fault_present() const { return pressure_loss_ || stuck_; }
  bool in_fault_state() const { return state_ == DeviceState::kFaultHold || state_ == DeviceState::kFaultDisabled; }

  // A control word the node accepted (its RPDO decoded and its setpoint was in range).
  Transition apply(const ControlWord& word);
  // The fault causes present now (they persist until cleared; clearing does not leave a fault state by itself).
  Transition set_fault_causes(bool pressure_loss, bool stuck);
  Transition rpdo_timeout();
  Transition nmt_stop();
  Transition reset();

 private:
  Transition go(DeviceState to, TransitionCause cause);
  DeviceState state_ = DeviceState::kNotReady;
  bool pressure_loss_ = false;
  bool stuck_ = false;
};

}  // namespace hil::can
