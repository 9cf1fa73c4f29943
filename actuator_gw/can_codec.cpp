#include "actuator_gw/can_codec.hpp"

#include <linux/can/error.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace hil::can {
namespace {

// Control word flag bits.
constexpr uint16_t kCwEnable = 1u << 0;
constexpr uint16_t kCwHold = 1u << 1;
constexpr uint16_t kCwFaultReset = 1u << 2;
constexpr uint16_t kCwDisable = 1u << 3;
constexpr uint16_t kCwReservedMask = 0x00F0;
constexpr unsigned kCounterShift = 8;

// Status word bits.
constexpr uint16_t kSwStateMask = 0x0007;
constexpr uint16_t kSwLimited = 1u << 3;
constexpr uint16_t kSwFaultPresent = 1u << 4;
constexpr uint16_t kSwPressureLow = 1u << 5;
constexpr uint16_t kSwStuck = 1u << 6;
constexpr uint16_t kSwRejected = 1u << 7;

uint16_t get_u16(const CanFrame& f, std::size_t at) {
  return static_cast<uint16_t>(f.data[at] | (f.data[at + 1] << 8));
}
int32_t get_i32(const CanFrame& f, std::size_t at) {
  const uint32_t u = static_cast<uint32_t>(f.data[at]) | (static_cast<uint32_t>(f.data[at + 1]) << 8) |
                     (static_cast<uint32_t>(f.data[at + 2]) << 16) | (static_cast<uint32_t>(f.data[at + 3]) << 24);
  return static_cast<int32_t>(u);
}
int32_t get_i24(const CanFrame& f, std::size_t at) {
  uint32_t u = static_cast<uint32_t>(f.data[at]) | (static_cast<uint32_t>(f.data[at + 1]) << 8) |
               (static_cast<uint32_t>(f.data[at + 2]) << 16);
  if (u & 0x800000u) u |= 0xFF000000u;  // sign-extend
  return static_cast<int32_t>(u);
}
void put_u16(CanFrame& f, std::size_t at, uint16_t v) {
  f.data[at] = static_cast<uint8_t>(v & 0xFF);
  f.data[at + 1] = static_cast<uint8_t>(v >> 8);
}
void put_i32(CanFrame& f, std::size_t at, int32_t v) {
  const auto u = static_cast<uint32_t>(v);
  for (std::size_t i = 0; i < 4; ++i) f.data[at + i] = static_cast<uint8_t>((u >> (8 * i)) & 0xFF);
}
void put_i24(CanFrame& f, std::size_t at, int32_t v) {
  const auto u = static_cast<uint32_t>(v);
  for (std::size_t i = 0; i < 3; ++i) f.data[at + i] = static_cast<uint8_t>((u >> (8 * i)) & 0xFF);
}

std::string hex_id(uint32_t id) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%03X", id);
  return buf;
}

DecodeResult fail(DecodeError error, const CanFrame& frame, const std::string& detail) {
  DecodeResult r;
  r.error = error;
  r.reason = std::string(to_string(error)) + ": " + detail + " (frame " + describe(frame) + ")";
  return r;
}
DecodeResult success(Message m) {
  DecodeResult r;
  r.message = std::move(m);
  return r;
}

bool valid_nmt_command(uint8_t c) {
  switch (static_cast<NmtCommandSpecifier>(c)) {
    case NmtCommandSpecifier::kStart:
    case NmtCommandSpecifier::kStop:
    case NmtCommandSpecifier::kEnterPreOperational:
    case NmtCommandSpecifier::kResetNode:
    case NmtCommandSpecifier::kResetCommunication:
      return true;
  }
  return false;
}
bool valid_nmt_state(uint8_t s) {
  switch (static_cast<NmtState>(s)) {
    case NmtState::kBootUp:
    case NmtState::kStopped:
    case NmtState::kOperational:
    case NmtState::kPreOperational:
      return true;
  }
  return false;
}

DecodeResult check_dlc(const CanFrame& frame, uint8_t expected, const char* what) {
  if (frame.dlc != expected)
    return fail(DecodeError::kWrongDlc, frame,
                std::string(what) + " needs DLC " + std::to_string(expected) + ", got " + std::to_string(frame.dlc));
  return {};
}

}  // namespace

bool valid_node_id(uint32_t node_id) { return node_id >= kMinNodeId && node_id <= kMaxNodeId; }

uint16_t pack(const ControlWord& w) {
  uint16_t v = static_cast<uint16_t>(w.counter) << kCounterShift;
  if (w.enable) v |= kCwEnable;
  if (w.hold) v |= kCwHold;
  if (w.fault_reset) v |= kCwFaultReset;
  if (w.disable) v |= kCwDisable;
  return v;
}
uint16_t pack(const StatusWord& w) {
  uint16_t v = static_cast<uint16_t>(static_cast<uint16_t>(w.counter_echo) << kCounterShift);
  v |= static_cast<uint16_t>(static_cast<uint8_t>(w.state) & kSwStateMask);
  if (w.limited) v |= kSwLimited;
  if (w.fault_present) v |= kSwFaultPresent;
  if (w.pressure_low) v |= kSwPressureLow;
  if (w.stuck) v |= kSwStuck;
  if (w.setpoint_rejected) v |= kSwRejected;
  return v;
}

std::string_view to_string(DecodeError e) {
  switch (e) {
    case DecodeError::kNone: return "ok";
    case DecodeError::kExtendedFrame: return "extended (29-bit) frame";
    case DecodeError::kRemoteFrame: return "remote frame";
    case DecodeError::kErrorFrame: return "error frame";
    case DecodeError::kUnknownCobId: return "unknown COB-ID";
    case DecodeError::kWrongDlc: return "wrong DLC";
    case DecodeError::kUnknownNmtCommand: return "unknown NMT command";
    case DecodeError::kInvalidNodeId: return "invalid node id";
    case DecodeError::kInvalidSyncCounter: return "invalid SYNC counter";
    case DecodeError::kReservedBitsSet: return "reserved bits set";
    case DecodeError::kInvalidDeviceState: return "invalid device state";
    case DecodeError::kInvalidNmtState: return "invalid NMT state";
    case DecodeError::kForceOutOfRange: return "force out of range";
  }
  return "unknown decode error";
}

std::string_view to_string(DeviceState s) {
  switch (s) {
    case DeviceState::kNotReady: return "NOT_READY";
    case DeviceState::kActive: return "ACTIVE";
    case DeviceState::kHold: return "HOLD";
    case DeviceState::kFaultHold: return "FAULT_HOLD";
    case DeviceState::kFaultDisabled: return "FAULT_DISABLED";
  }
  return "INVALID";
}
std::string_view to_string(NmtState s) {
  switch (s) {
    case NmtState::kBootUp: return "boot-up";
    case NmtState::kStopped: return "stopped";
    case NmtState::kOperational: return "operational";
    case NmtState::kPreOperational: return "pre-operational";
  }
  return "invalid";
}

DecodeResult decode(const CanFrame& frame, const DecodeLimits& limits) {
  if (frame.error) return fail(DecodeError::kErrorFrame, frame, "controller error frame");
  if (frame.extended) return fail(DecodeError::kExtendedFrame, frame, "this protocol uses 11-bit identifiers only");
  if (frame.remote) return fail(DecodeError::kRemoteFrame, frame, "remote frames are not used");
  if (frame.id > kMaxStandardId) return fail(DecodeError::kUnknownCobId, frame, "identifier beyond 11 bits");
  if (frame.dlc > kMaxDataBytes) return fail(DecodeError::kWrongDlc, frame, "DLC beyond 8");

  const uint32_t id = frame.id;
  if (id == kCobNmt) {
    if (auto r = check_dlc(frame, kDlcNmt, "NMT"); !r.ok()) return r;
    if (!valid_nmt_command(frame.data[0]))
      return fail(DecodeError::kUnknownNmtCommand, frame, "command specifier " + std::to_string(frame.data[0]));
    if (frame.data[1] > kMaxNodeId)
      return fail(DecodeError::kInvalidNodeId, frame, "node id " + std::to_string(frame.data[1]) + " > 127");
    return success(NmtCommand{static_cast<NmtCommandSpecifier>(frame.data[0]), frame.data[1]});
  }
  if (id == kCobSync) {
    if (frame.dlc == 0) return success(Sync{0});
    if (frame.dlc != 1) return fail(DecodeError::kWrongDlc, frame, "SYNC needs DLC 0 or 1, got " + std::to_string(frame.dlc));
    if (frame.data[0] == 0 || frame.data[0] > kMaxSyncCounter)
      return fail(DecodeError::kInvalidSyncCounter, frame, "counter " + std::to_string(frame.data[0]) + " not in 1..240");
    return success(Sync{frame.data[0]});
  }
  const uint32_t base = id & ~0x7Fu;
  const uint8_t node = static_cast<uint8_t>(id & 0x7Fu);
  if (node == 0) return fail(DecodeError::kUnknownCobId, frame, hex_id(id) + " is not in the protocol's table");

  if (base == kCobEmcyBase) {
    if (auto r = check_dlc(frame, kDlcEmcy, "EMCY"); !r.ok()) return r;
    if (frame.data[3] > kMaxDeviceStateCode)
      return fail(DecodeError::kInvalidDeviceState, frame, "device state code " + std::to_string(frame.data[3]));
    if (frame.data[5] || frame.data[6] || frame.data[7])
      return fail(DecodeError::kReservedBitsSet, frame, "EMCY bytes 5..7 must be 0");
    Emergency e;
    e.node_id = node;
    e.error_code = get_u16(frame, 0);
    e.error_register = frame.data[2];
    e.device_state = static_cast<DeviceState>(frame.data[3]);
    e.detail = frame.data[4];
    return success(e);
  }
  if (base == kCobTpdo1Base) {
    if (auto r = check_dlc(frame, kDlcTpdo1, "TPDO1"); !r.ok()) return r;
    const uint16_t sw = get_u16(frame, 0);
    if ((sw & kSwStateMask) > kMaxDeviceStateCode)
      return fail(DecodeError::kInvalidDeviceState, frame, "status word state code " + std::to_string(sw & kSwStateMask));
    Tpdo t;
    t.node_id = node;
    t.status.state = static_cast<DeviceState>(sw & kSwStateMask);
    t.status.limited = sw & kSwLimited;
    t.status.fault_present = sw & kSwFaultPresent;
    t.status.pressure_low = sw & kSwPressureLow;
    t.status.stuck = sw & kSwStuck;
    t.status.setpoint_rejected = sw & kSwRejected;
    t.status.counter_echo = static_cast<uint8_t>(sw >> kCounterShift);
    t.force_N = get_i24(frame, 2);
    t.stroke_um = get_i24(frame, 5);
    return success(t);
  }
  if (base == kCobRpdo1Base) {
    if (auto r = check_dlc(frame, kDlcRpdo1, "RPDO1"); !r.ok()) return r;
    const uint16_t cw = get_u16(frame, 0);
    if (cw & kCwReservedMask) return fail(DecodeError::kReservedBitsSet, frame, "control word bits 4..7 must be 0");
    Rpdo p;
    p.node_id = node;
    p.control.enable = cw & kCwEnable;
    p.control.hold = cw & kCwHold;
    p.control.fault_reset = cw & kCwFaultReset;
    p.control.disable = cw & kCwDisable;
    p.control.counter = static_cast<uint8_t>(cw >> kCounterShift);
    p.force_setpoint_N = get_i32(frame, 2);
    const int64_t limit = std::min<int64_t>(limits.force_limit_N, kMaxWireForce_N);
    if (std::llabs(static_cast<int64_t>(p.force_setpoint_N)) > limit)
      return fail(DecodeError::kForceOutOfRange, frame,
                  "setpoint " + std::to_string(p.force_setpoint_N) + " N beyond +-" + std::to_string(limit) + " N");
    return success(p);
  }
  if (base == kCobHeartbeatBase) {
    if (auto r = check_dlc(frame, kDlcHeartbeat, "heartbeat"); !r.ok()) return r;
    if (!valid_nmt_state(frame.data[0]))
      return fail(DecodeError::kInvalidNmtState, frame, "NMT state " + std::to_string(frame.data[0]));
    return success(Heartbeat{node, static_cast<NmtState>(frame.data[0])});
  }
  return fail(DecodeError::kUnknownCobId, frame, hex_id(id) + " is not in the protocol's table");
}

namespace {
void require_node(uint8_t node, const char* what) {
  if (!valid_node_id(node))
    throw std::invalid_argument(std::string(what) + ": node id " + std::to_string(node) + " not in 1..127");
}
void require_int24(int32_t v, const char* what) {
  if (v < kInt24Min || v > kInt24Max)
    throw std::invalid_argument(std::string(what) + " " + std::to_string(v) + " beyond the 24-bit wire range");
}
}  // namespace

CanFrame encode(const Message& message) {
  CanFrame f;
  std::visit(
      [&f](const auto& m) {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, NmtCommand>) {
          if (m.node_id > kMaxNodeId) throw std::invalid_argument("NMT: node id beyond 127");
          f.id = kCobNmt;
          f.dlc = kDlcNmt;
          f.data[0] = static_cast<uint8_t>(m.command);
          f.data[1] = m.node_id;
        } else if constexpr (std::is_same_v<T, Sync>) {
          if (m.counter > kMaxSyncCounter) throw std::invalid_argument("SYNC: counter beyond 240");
          f.id = kCobSync;
          f.dlc = m.counter == 0 ? 0 : 1;
          f.data[0] = m.counter;
        } else if constexpr (std::is_same_v<T, Emergency>) {
          require_node(m.node_id, "EMCY");
          f.id = kCobEmcyBase + m.node_id;
          f.dlc = kDlcEmcy;
          put_u16(f, 0, m.error_code);
          f.data[2] = m.error_register;
          f.data[3] = static_cast<uint8_t>(m.device_state);
          f.data[4] = m.detail;
        } else if constexpr (std::is_same_v<T, Rpdo>) {
          require_node(m.node_id, "RPDO1");
          if (m.force_setpoint_N > kMaxWireForce_N || m.force_setpoint_N < -kMaxWireForce_N)
            throw std::invalid_argument("RPDO1: force setpoint beyond the wire range");
          f.id = kCobRpdo1Base + m.node_id;
          f.dlc = kDlcRpdo1;
          put_u16(f, 0, pack(m.control));
          put_i32(f, 2, m.force_setpoint_N);
        } else if constexpr (std::is_same_v<T, Tpdo>) {
          require_node(m.node_id, "TPDO1");
          require_int24(m.force_N, "TPDO1: force");
          require_int24(m.stroke_um, "TPDO1: stroke");
          f.id = kCobTpdo1Base + m.node_id;
          f.dlc = kDlcTpdo1;
          put_u16(f, 0, pack(m.status));
          put_i24(f, 2, m.force_N);
          put_i24(f, 5, m.stroke_um);
        } else if constexpr (std::is_same_v<T, Heartbeat>) {
          require_node(m.node_id, "heartbeat");
          f.id = kCobHeartbeatBase + m.node_id;
          f.dlc = kDlcHeartbeat;
          f.data[0] = static_cast<uint8_t>(m.state);
        }
      },
      message);
  return f;
}

int32_t force_to_wire(double force_N, bool* was_limited, bool* was_invalid) {
  if (was_limited) *was_limited = false;
  if (was_invalid) *was_invalid = false;
  if (!std::isfinite(force_N)) {
    if (was_invalid) *was_invalid = true;
    return 0;
  }
  const double r = std::round(force_N);
  if (r > kMaxWireForce_N) {
    if (was_limited) *was_limited = true;
    return kMaxWireForce_N;
  }
  if (r < -kMaxWireForce_N) {
    if (was_limited) *was_limited = true;
    return -kMaxWireForce_N;
  }
  return static_cast<int32_t>(r);
}
double force_from_wire(int32_t force_N) { return static_cast<double>(force_N); }

int32_t stroke_to_wire(double stroke_m, bool* was_limited) {
  constexpr double kUmPerM = 1e6;
  if (was_limited) *was_limited = false;
  if (!std::isfinite(stroke_m)) {
    if (was_limited) *was_limited = true;
    return 0;
  }
  const double r = std::round(stroke_m * kUmPerM);
  if (r > kMaxWireStroke_um || r < -kMaxWireStroke_um) {
    if (was_limited) *was_limited = true;
    return r > 0 ? kMaxWireStroke_um : -kMaxWireStroke_um;
  }
  return static_cast<int32_t>(r);
}
double stroke_from_wire(int32_t stroke_um) { return static_cast<double>(stroke_um) * 1e-6; }

std::string describe(const CanFrame& frame) {
  std::ostringstream s;
  char buf[24];
  std::snprintf(buf, sizeof buf, frame.extended ? "0x%08X" : "0x%03X", frame.id);
  s << buf << (frame.error ? " ERR" : "") << (frame.remote ? " RTR" : "") << " [" << int(frame.dlc) << "]";
  for (std::size_t i = 0; i < frame.dlc && i < kMaxDataBytes; ++i) {
    std::snprintf(buf, sizeof buf, " %02X", frame.data[i]);
    s << buf;
  }
  return s.str();
}

std::vector<CanIdFilter> master_accept_filters() {
  constexpr uint32_t kRange = 0x780;  // the 7-bit node id free: a function code's 128 COB-IDs
  return {{kCobNmt, kMaxStandardId},
          {kCobSync, kRange},  // SYNC and EMCY (0x080 + node)
          {kCobTpdo1Base, kRange},
          {kCobRpdo1Base, kRange},
          {kCobHeartbeatBase, kRange}};
}

std::vector<CanIdFilter> node_accept_filters(const std::vector<uint8_t>& node_ids) {
  std::vector<CanIdFilter> f{{kCobNmt, kMaxStandardId}, {kCobSync, kMaxStandardId}};
  for (const uint8_t n : node_ids) {
    const CanIdFilter rpdo{kCobRpdo1Base + n, kMaxStandardId};
    if (std::find(f.begin(), f.end(), rpdo) == f.end()) f.push_back(rpdo);
  }
  return f;
}

std::string describe(const Message& message) {
  std::ostringstream s;
  std::visit(
      [&s](const auto& m) {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, NmtCommand>) {
          s << "NMT command 0x" << std::hex << int(static_cast<uint8_t>(m.command)) << std::dec << " to node "
            << int(m.node_id);
        } else if constexpr (std::is_same_v<T, Sync>) {
          s << "SYNC counter " << int(m.counter);
        } else if constexpr (std::is_same_v<T, Emergency>) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "%04X", m.error_code);
          s << "EMCY node " << int(m.node_id) << " code 0x" << buf << " register 0x" << std::hex
            << int(m.error_register) << std::dec << " state " << to_string(m.device_state) << " detail "
            << int(m.detail);
        } else if constexpr (std::is_same_v<T, Rpdo>) {
          s << "RPDO1 node " << int(m.node_id) << " enable " << m.control.enable << " hold " << m.control.hold
            << " reset " << m.control.fault_reset << " disable " << m.control.disable << " counter "
            << int(m.control.counter) << " setpoint " << m.force_setpoint_N << " N";
        } else if constexpr (std::is_same_v<T, Tpdo>) {
          s << "TPDO1 node " << int(m.node_id) << " state " << to_string(m.status.state) << " counter "
            << int(m.status.counter_echo) << " force " << m.force_N << " N stroke " << m.stroke_um << " um";
          if (m.status.limited) s << " limited";
          if (m.status.fault_present) s << " fault";
          if (m.status.pressure_low) s << " pressure-low";
          if (m.status.stuck) s << " stuck";
          if (m.status.setpoint_rejected) s << " rejected";
        } else if constexpr (std::is_same_v<T, Heartbeat>) {
          s << "heartbeat node " << int(m.node_id) << " " << to_string(m.state);
        }
      },
      message);
  return s.str();
}

BusErrorReport classify_error_frame(const CanFrame& frame) {
  BusErrorReport r;
  const uint32_t cls = frame.id;
  std::ostringstream text;
  auto add = [&text](const char* t) {
    if (text.tellp() > 0) text << "; ";
    text << t;
  };
  if (cls & CAN_ERR_TX_TIMEOUT) { r.tx_timeout = true; add("tx timeout"); }
  if (cls & CAN_ERR_LOSTARB) { r.lost_arbitration = true; add("lost arbitration"); }
  if (cls & CAN_ERR_CRTL) {
    r.controller_problem = true;
    const uint8_t c = frame.dlc > 1 ? frame.data[1] : 0;
    std::string d = "controller problem";
    if (c & CAN_ERR_CRTL_RX_OVERFLOW) d += ": rx overflow";
    if (c & CAN_ERR_CRTL_TX_OVERFLOW) d += ": tx overflow";
    if (c & CAN_ERR_CRTL_RX_WARNING) d += ": rx warning";
    if (c & CAN_ERR_CRTL_TX_WARNING) d += ": tx warning";
    if (c & CAN_ERR_CRTL_RX_PASSIVE) { d += ": rx passive"; r.error_passive = true; }
    if (c & CAN_ERR_CRTL_TX_PASSIVE) { d += ": tx passive"; r.error_passive = true; }
    if (c & CAN_ERR_CRTL_ACTIVE) d += ": back to error active";
    add(d.c_str());
  }
  if (cls & CAN_ERR_PROT) { r.protocol_violation = true; add("protocol violation"); }
  if (cls & CAN_ERR_TRX) { r.transceiver = true; add("transceiver"); }
  if (cls & CAN_ERR_ACK) { r.no_ack = true; add("no ACK"); }
  if (cls & CAN_ERR_BUSOFF) { r.bus_off = true; add("bus-off"); }
  if (cls & CAN_ERR_BUSERROR) { r.bus_error = true; add("bus error"); }
  if (cls & CAN_ERR_RESTARTED) { r.restarted = true; add("controller restarted"); }
  r.text = text.tellp() > 0 ? text.str() : "error frame without class bits";
  return r;
}

}  // namespace hil::can
