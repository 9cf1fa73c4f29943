#include "actuator_gw/cylinder_node.hpp"

#include <cmath>
#include <stdexcept>

namespace hil::can {

std::string CylinderNodeConfig::validate() const {
  const std::string where = "cylinder '" + name + "' (node " + std::to_string(node_id) + "): ";
  if (!valid_node_id(node_id)) return where + "node id must be in 1..127";
  if (const std::string e = dynamics.validate(); !e.empty()) return where + e;
  if (dynamics.force_max_N > kMaxWireForce_N) return where + "force_max_N beyond the protocol's range (8388607 N)";
  if (!(control_period_s > 0.0)) return where + "control_period_s must be > 0";
  if (!(heartbeat_period_s > 0.0)) return where + "heartbeat_period_s must be > 0";
  return {};
}

CylinderNode::CylinderNode(CylinderNodeConfig config) : config_(std::move(config)) {
  if (const std::string e = config_.validate(); !e.empty()) throw std::invalid_argument(e);
}

std::vector<CanFrame> CylinderNode::out(std::vector<CanFrame> frames) const {
  if (silent_) frames.clear();
  return frames;
}

CanFrame CylinderNode::emergency(uint16_t code, uint8_t detail) const {
  Emergency e;
  e.node_id = config_.node_id;
  e.error_code = code;
  e.error_register = code == emcy::kNoError ? 0 : error_register::kGeneric;
  if ((code & 0xFF00) == 0x8100 || (code & 0xFF00) == 0x8200) e.error_register |= error_register::kCommunication;
  if ((code & 0xFF00) == 0xFF00) e.error_register |= error_register::kManufacturer;
  e.device_state = machine_.state();
  e.detail = detail;
  return encode(e);
}

std::vector<CanFrame> CylinderNode::power_on(double now_s) {
  machine_.reset();
  nmt_ = NmtState::kPreOperational;
  last_heartbeat_s_ = now_s;
  force_N_ = hold_force_N_ = pending_setpoint_N_ = active_setpoint_N_ = 0.0;
  return out({encode(Heartbeat{config_.node_id, NmtState::kBootUp})});
}

std::vector<CanFrame> CylinderNode::on_transition(const Transition& t, uint16_t code_hint) {
  if (!t.changed()) return {};
  if (t.to == DeviceState::kHold || t.to == DeviceState::kFaultHold) hold_force_N_ = force_N_;
  switch (t.cause) {
    case TransitionCause::kPressureLoss: return {emergency(emcy::kPressureLoss, 0)};
    case TransitionCause::kStuck: return {emergency(emcy::kStuck, 0)};
    case TransitionCause::kDisableRequested: return {emergency(emcy::kDisableRequested, 0)};
    case TransitionCause::kRpdoTimeout: return {emergency(emcy::kLifeGuard, 0)};
    case TransitionCause::kFaultReset: return {emergency(emcy::kNoError, 0)};
    default: break;
  }
  if (code_hint != emcy::kNoError) return {emergency(code_hint, 0)};
  return {};
}

std::vector<CanFrame> CylinderNode::reject_rpdo(const DecodeResult& r, const CanFrame& frame) {
  rejected_ = true;
  ++rejected_rpdos_;
  const uint16_t code = r.error == DecodeError::kForceOutOfRange ? emcy::kSetpointOutOfRange : emcy::kPdoLength;
  return out({emergency(code, frame.dlc)});
}

std::vector<CanFrame> CylinderNode::on_nmt(const NmtCommand& c) {
  if (c.node_id != 0 && c.node_id != config_.node_id) return {};
  switch (c.command) {
    case NmtCommandSpecifier::kStart:
      nmt_ = NmtState::kOperational;
      syncs_without_rpdo_ = 0;
      return {};
    case NmtCommandSpecifier::kStop:
      nmt_ = NmtState::kStopped;
      return out(on_transition(machine_.nmt_stop(), emcy::kNoError));
    case NmtCommandSpecifier::kEnterPreOperational:
      nmt_ = NmtState::kPreOperational;
      return out(on_transition(machine_.nmt_stop(), emcy::kNoError));
    case NmtCommandSpecifier::kResetNode: {
      const Transition t = machine_.reset();
      if (t.to == DeviceState::kFaultHold) hold_force_N_ = force_N_;
      pending_setpoint_N_ = active_setpoint_N_ = 0.0;
      nmt_ = NmtState::kPreOperational;
      return out({encode(Heartbeat{config_.node_id, NmtState::kBootUp})});
    }
    case NmtCommandSpecifier::kResetCommunication:
      nmt_ = NmtState::kPreOperational;
      return out({encode(Heartbeat{config_.node_id, NmtState::kBootUp})});
  }
  return {};
}

std::vector<CanFrame> CylinderNode::receive(const CanFrame& frame) {
  if (frame.error || frame.extended || frame.remote) return {};
  const bool my_rpdo = frame.id == kCobRpdo1Base + config_.node_id;
  DecodeLimits limits;
  limits.force_limit_N = static_cast<int32_t>(std::floor(config_.dynamics.force_max_N));
  const DecodeResult r = decode(frame, limits);
  if (!r.ok()) {
    if (my_rpdo && nmt_ == NmtState::kOperational) return reject_rpdo(r, frame);
    return {};
  }
  if (const auto* nmt = std::get_if<NmtCommand>(&*r.message)) return on_nmt(*nmt);
  if (std::holds_alternative<Sync>(*r.message)) return on_sync();
  if (const auto* rpdo = std::get_if<Rpdo>(&*r.message)) {
    if (!my_rpdo || nmt_ != NmtState::kOperational) return {};
    rejected_ = false;
    rpdo_since_sync_ = true;
    counter_echo_ = rpdo->control.counter;
    pending_setpoint_N_ = force_from_wire(rpdo->force_setpoint_N);
    return out(on_transition(machine_.apply(rpdo->control), emcy::kNoError));
  }
  return {};  // TPDOs, heartbeats and EMCYs of other nodes
}

std::vector<CanFrame> CylinderNode::on_sync() {
  ++syncs_;
  std::vector<CanFrame> frames;
  if (nmt_ == NmtState::kOperational && config_.rpdo_timeout_syncs > 0) {
    syncs_without_rpdo_ = rpdo_since_sync_ ? 0 : syncs_without_rpdo_ + 1;
    if (syncs_without_rpdo_ >= config_.rpdo_timeout_syncs) {
      for (auto& f : on_transition(machine_.rpdo_timeout(), emcy::kNoError)) frames.push_back(f);
    }
  }
  rpdo_since_sync_ = false;
  active_setpoint_N_ = pending_setpoint_N_;

  double target = 0.0;
  switch (machine_.state()) {
    case DeviceState::kActive: target = active_setpoint_N_; break;
    case DeviceState::kHold:
    case DeviceState::kFaultHold: target = hold_force_N_; break;
    case DeviceState::kNotReady:
    case DeviceState::kFaultDisabled: target = 0.0; break;
  }
  if (pressure_loss_) target = 0.0;
  limited_ = false;
  if (!stuck_) {
    const CylinderStep s = step_cylinder_force(config_.dynamics, force_N_, target, config_.control_period_s);
    force_N_ = s.force_N;
    limited_ = s.limited;
  }
  if (nmt_ == NmtState::kOperational) {
    Tpdo t;
    t.node_id = config_.node_id;
    t.status.state = machine_.state();
    t.status.limited = limited_;
    t.status.fault_present = machine_.fault_present();
    t.status.pressure_low = pressure_loss_;
    t.status.stuck = stuck_;
    t.status.setpoint_rejected = rejected_;
    t.status.counter_echo = counter_echo_;
    t.force_N = force_to_wire(force_N_);
    t.stroke_um = stroke_to_wire(stroke_m_);
    frames.push_back(encode(t));
  }
  return out(std::move(frames));
}

std::vector<CanFrame> CylinderNode::poll(double now_s) {
  if (now_s - last_heartbeat_s_ < config_.heartbeat_period_s) return {};
  last_heartbeat_s_ = now_s;
  if (nmt_ == NmtState::kBootUp) return {};
  return out({encode(Heartbeat{config_.node_id, nmt_})});
}

std::vector<CanFrame> CylinderNode::set_fault(CylinderFault fault, bool active) {
  switch (fault) {
    case CylinderFault::kSilent:
      silent_ = active;
      return {};
    case CylinderFault::kStuck: stuck_ = active; break;
    case CylinderFault::kPressureLoss: pressure_loss_ = active; break;
  }
  return out(on_transition(machine_.set_fault_causes(pressure_loss_, stuck_), emcy::kNoError));
}

}  // namespace hil::can
