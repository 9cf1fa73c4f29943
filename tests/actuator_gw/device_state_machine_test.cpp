// The device state machine follows the transition table of device_state_machine.hpp.
#include "actuator_gw/device_state_machine.hpp"

#include <gtest/gtest.h>

namespace hil::can {
namespace {

ControlWord enable() { ControlWord w; w.enable = true; return w; }
ControlWord hold() { ControlWord w; w.enable = true; w.hold = true; return w; }
ControlWord reset() { ControlWord w; w.fault_reset = true; return w; }

TEST(DeviceStateMachine, EnableHoldAndWatchdog) {
  DeviceStateMachine sm;
  EXPECT_EQ(sm.state(), DeviceState::kNotReady);
  EXPECT_EQ(sm.apply(enable()).to, DeviceState::kActive);
  const Transition t = sm.apply(hold());
  EXPECT_TRUE(t.changed());
  EXPECT_EQ(t.from, DeviceState::kActive);
  EXPECT_EQ(t.to, DeviceState::kHold);
  sm.apply(enable());
  EXPECT_EQ(sm.rpdo_timeout().to, DeviceState::kHold);
  EXPECT_EQ(sm.rpdo_timeout().cause, TransitionCause::kNone);  // already HOLD
  sm.apply(enable());
  EXPECT_EQ(sm.nmt_stop().to, DeviceState::kHold);
  sm.apply(ControlWord{});  // enable = 0, hold = 0
  EXPECT_EQ(sm.state(), DeviceState::kHold);
}

TEST(DeviceStateMachine, StuckHoldsUntilResetAfterCauseCleared) {
  DeviceStateMachine sm;
  sm.apply(enable());
  const Transition t = sm.set_fault_causes(false, true);
  EXPECT_EQ(t.to, DeviceState::kFaultHold);
  EXPECT_EQ(t.cause, TransitionCause::kStuck);
  EXPECT_EQ(sm.apply(enable()).to, DeviceState::kFaultHold);  // ignored in a fault state
  EXPECT_EQ(sm.apply(reset()).to, DeviceState::kFaultHold);   // cause still present
  sm.set_fault_causes(false, false);
  EXPECT_EQ(sm.state(), DeviceState::kFaultHold);  // clearing the cause alone does not leave
  EXPECT_EQ(sm.apply(reset()).to, DeviceState::kHold);
  EXPECT_EQ(sm.apply(enable()).to, DeviceState::kActive);
}

TEST(DeviceStateMachine, PressureLossDisablesFromAnyStateAndDominatesStuck) {
  DeviceStateMachine sm;
  sm.set_fault_causes(false, true);
  EXPECT_EQ(sm.state(), DeviceState::kFaultHold);
  EXPECT_EQ(sm.set_fault_causes(true, true).to, DeviceState::kFaultDisabled);
  sm.set_fault_causes(false, true);
  EXPECT_EQ(sm.apply(reset()).to, DeviceState::kFaultDisabled);  // stuck still present
  sm.set_fault_causes(false, false);
  EXPECT_EQ(sm.apply(reset()).to, DeviceState::kHold);
}

TEST(DeviceStateMachine, DisableRequestAndResetNode) {
  DeviceStateMachine sm;
  sm.apply(enable());
  ControlWord off;
  off.disable = true;
  EXPECT_EQ(sm.apply(off).to, DeviceState::kFaultDisabled);
  EXPECT_EQ(sm.reset().to, DeviceState::kNotReady);
  sm.set_fault_causes(true, false);
  const Transition t = sm.reset();
  EXPECT_EQ(t.to, DeviceState::kFaultDisabled);  // a persisting cause is re-applied after reset
}

}  // namespace
}  // namespace hil::can
