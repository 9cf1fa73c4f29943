#pragma once
// The status octet of ActuatorState (one per cylinder, topic actuators/state): written by actuator_gw,
// read by mpc, checked by idl/sample_checks.hpp. One definition for all three.
//
//   bits 0..2  the node's device state: 0 NOT_READY, 1 ACTIVE, 2 HOLD, 3 FAULT_HOLD, 4 FAULT_DISABLED
//              (the CiA 408-style states of actuator_gw/can_codec.hpp, DeviceState)
//   bit 3      not carried: the entry is not this sample's (a gateway of one interface group publishes the
//              full width and marks every cylinder of the other groups so; docs/actuator_gw.md, "Several
//              gateways"). The status byte is then exactly 0x08 and force and stroke are 0.
//   bits 4..5  reserved, zero
//   bit 6      node lost (no heartbeat within the consumer timeout)
//   bit 7      no feedback (no TPDO answered the last SYNC; force and stroke are the last known values)
#include <cstdint>

namespace hil::dds {

inline constexpr uint8_t kStatusDeviceStateMask = 0x07;
inline constexpr uint8_t kStatusNotCarried = 0x08;
inline constexpr uint8_t kStatusReservedBits = 0x30;
inline constexpr uint8_t kStatusNodeLost = 0x40;
inline constexpr uint8_t kStatusNoFeedback = 0x80;
inline constexpr uint8_t kDeviceActive = 1;
inline constexpr uint8_t kDeviceFaultHold = 3;
inline constexpr uint8_t kDeviceFaultDisabled = 4;
inline constexpr uint8_t kMaxDeviceState = 4;

// The entry is not carried by this sample (another gateway's cylinder).
constexpr bool actuator_status_not_carried(uint8_t status) { return (status & kStatusNotCarried) != 0; }

// A cylinder that cannot follow commands: FAULT_HOLD, FAULT_DISABLED or its node lost.
constexpr bool actuator_status_faulty(uint8_t status) {
  const uint8_t dev = status & kStatusDeviceStateMask;
  return dev == kDeviceFaultHold || dev == kDeviceFaultDisabled || (status & kStatusNodeLost) != 0;
}

}  // namespace hil::dds
