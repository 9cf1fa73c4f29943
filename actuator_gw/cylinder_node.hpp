#pragma once
// One simulated hydraulic cylinder as a CANopen node: frames in, frames out; no sockets, no clock of its own.
//
// cylinder_sim owns one CylinderNode per configured cylinder and feeds it every frame of its bus. The node
//   - answers NMT (start, stop, enter pre-operational, reset node / communication; node id 0 = all), and sends
//     its boot-up heartbeat after power-on and reset;
//   - in NMT operational accepts its RPDO1: the control word acts on reception (HOLD must not wait for the
//     next SYNC), the setpoint becomes active at the next SYNC (synchronous PDO, CiA 301 transmission type 1);
//     a malformed RPDO1 (wrong DLC, reserved bits) or one beyond the node's force limit is rejected with an
//     EMCY and changes nothing else;
//   - on every SYNC advances its force dynamics by one control period (cylinder_dynamics.hpp) and, when
//     operational, answers with its TPDO1 (status word, measured force, stroke);
//   - runs a node-side watchdog: SYNCs without an RPDO1 in between (rpdo_timeout_syncs in a row) take ACTIVE
//     to HOLD with EMCY 0x8130;
//   - produces its heartbeat every heartbeat_period_s of the time given to poll();
//   - takes the injected faults stuck (force frozen, FAULT_HOLD), pressure loss (force decays to zero,
//     FAULT_DISABLED) and silent (sends nothing at all, keeps simulating), with an EMCY on entering a fault
//     state and an EMCY "error reset" when a fault reset leaves it.
// Force targets per state: ACTIVE the setpoint; HOLD and FAULT_HOLD the force measured on entering the state;
// NOT_READY and FAULT_DISABLED zero. Stroke is not simulated (the node does not know the structure): it
// reports the value last given to set_stroke_m() (0 by default).
#include <cstdint>
#include <string>
#include <vector>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/cylinder_dynamics.hpp"
#include "actuator_gw/device_state_machine.hpp"

namespace hil::can {

struct CylinderNodeConfig {
  static constexpr double kDefaultControlPeriod_s = 0.01;
  static constexpr double kDefaultHeartbeatPeriod_s = 0.1;
  static constexpr uint32_t kDefaultRpdoTimeoutSyncs = 3;

  std::string name;
  uint8_t node_id = 1;
  CylinderDynamicsParams dynamics;
  double control_period_s = kDefaultControlPeriod_s;  // time advanced per SYNC
  double heartbeat_period_s = kDefaultHeartbeatPeriod_s;
  uint32_t rpdo_timeout_syncs = kDefaultRpdoTimeoutSyncs;  // 0 disables the node-side watchdog

  std::string validate() const;  // empty when valid
};

enum class CylinderFault : uint8_t { kStuck, kPressureLoss, kSilent };

class CylinderNode final {
 public:
  explicit CylinderNode(CylinderNodeConfig config);

  // Power-on: NMT pre-operational, device NOT_READY, boot-up heartbeat.
  std::vector<CanFrame> power_on(double now_s);
  // Any frame seen on the bus; returns the frames to send in answer.
  std::vector<CanFrame> receive(const CanFrame& frame);
  // Heartbeat producer; call often (every few ms) with a monotonic time in seconds.
  std::vector<CanFrame> poll(double now_s);
  // Sets or clears an injected fault; returns the EMCY to send (if any).
  std::vector<CanFrame> set_fault(CylinderFault fault, bool active);
  void set_stroke_m(double stroke_m) { stroke_m_ = stroke_m; }

  const CylinderNodeConfig& config() const { return config_; }
  DeviceState device_state() const { return machine_.state(); }
  NmtState nmt_state() const { return nmt_; }
  double force_N() const { return force_N_; }
  double active_setpoint_N() const { return active_setpoint_N_; }
  bool silent() const { return silent_; }
  uint64_t rejected_rpdos() const { return rejected_rpdos_; }
  uint64_t syncs() const { return syncs_; }

 private:
  std::vector<CanFrame> on_transition(const Transition& t, uint16_t emcy_code_hint);
  std::vector<CanFrame> on_sync();
  std::vector<CanFrame> on_nmt(const NmtCommand& c);
  std::vector<CanFrame> reject_rpdo(const DecodeResult& r, const CanFrame& frame);
  CanFrame emergency(uint16_t code, uint8_t detail) const;
  std::vector<CanFrame> out(std::vector<CanFrame> frames) const;

  CylinderNodeConfig config_;
  DeviceStateMachine machine_;
  NmtState nmt_ = NmtState::kBootUp;
  double force_N_ = 0.0;
  double hold_force_N_ = 0.0;
  double pending_setpoint_N_ = 0.0;
  double active_setpoint_N_ = 0.0;
  double stroke_m_ = 0.0;
  bool limited_ = false;
  bool rejected_ = false;
  bool rpdo_since_sync_ = false;
  uint32_t syncs_without_rpdo_ = 0;
  uint8_t counter_echo_ = 0;
  bool stuck_ = false;
  bool pressure_loss_ = false;
  bool silent_ = false;
  double last_heartbeat_s_ = -1.0;
  uint64_t rejected_rpdos_ = 0;
  uint64_t syncs_ = 0;
};

}  // namespace hil::can
