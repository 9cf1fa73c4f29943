#pragma once
// The CAN protocol between actuator_gw and the hydraulic cylinders: encoding and decoding, no sockets.
//
// A documented subset of CANopen (CiA 301) with CiA 408-style (fluid power) device states; docs/can-protocol.md,
// "The protocol" is the reference for COB-IDs, byte layouts and units, docs/actuator_gw.md, "Timing" for the
// timing. All multi-byte fields are little-endian (CANopen byte order). Node ids are 1..127.
//
//   COB-ID        frame       DLC  layout
//   0x000         NMT          2   [0] command specifier, [1] node id (0 = all nodes)
//   0x080         SYNC        0|1  [0] counter 1..240 (optional)
//   0x080+id      EMCY         8   [0..1] error code u16, [2] error register, [3] device state, [4] detail, [5..7] 0
//   0x180+id      TPDO1        8   [0..1] status word u16, [2..4] measured force int24 (1 N), [5..7] stroke int24 (1 um)
//   0x200+id      RPDO1        6   [0..1] control word u16, [2..5] force setpoint int32 (1 N)
//   0x700+id      heartbeat    1   [0] NMT state
//
// decode() accepts exactly these frames and rejects everything else with a DecodeError and a text that says
// what was wrong: an extended, remote or error frame, an identifier outside the table, a wrong DLC, a reserved
// bit or byte that is not zero, an unknown NMT command, state or SYNC counter, a force beyond the limit.
// encode() is the inverse: decode(encode(m)) == m for every valid message m (the fuzz target checks it).
// Values are scaled integers with the unit in the field name; force_to_wire() and friends do the scaling.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "actuator_gw/can_frame.hpp"

namespace hil::can {

// ---- identifiers (CiA 301 predefined connection set) ----
inline constexpr uint32_t kCobNmt = 0x000;
inline constexpr uint32_t kCobSync = 0x080;
inline constexpr uint32_t kCobEmcyBase = 0x080;
inline constexpr uint32_t kCobTpdo1Base = 0x180;
inline constexpr uint32_t kCobRpdo1Base = 0x200;
inline constexpr uint32_t kCobHeartbeatBase = 0x700;
inline constexpr uint8_t kMinNodeId = 1;
inline constexpr uint8_t kMaxNodeId = 127;

// ---- DLCs ----
inline constexpr uint8_t kDlcNmt = 2;
inline constexpr uint8_t kDlcEmcy = 8;
inline constexpr uint8_t kDlcTpdo1 = 8;
inline constexpr uint8_t kDlcRpdo1 = 6;
inline constexpr uint8_t kDlcHeartbeat = 1;
inline constexpr uint8_t kMaxSyncCounter = 240;  // CiA 301: synchronous counter overflow value 2..240

// ---- ranges of the scaled integers ----
// Measured force and stroke travel as 24-bit two's complement; the setpoint as int32 but limited to the same
// range, so that whatever a node may report it can also be commanded.
inline constexpr int32_t kInt24Max = (1 << 23) - 1;
inline constexpr int32_t kInt24Min = -(1 << 23);
inline constexpr int32_t kMaxWireForce_N = kInt24Max;      // 8.388607 MN, 1 N per bit
inline constexpr int32_t kMaxWireStroke_um = kInt24Max;    // 8.388607 m, 1 um per bit

bool valid_node_id(uint32_t node_id);

// ---- NMT (network management) ----
enum class NmtCommandSpecifier : uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
// NMT state of a node as it appears in its heartbeat.
enum class NmtState : uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};

// ---- device state (CiA 408-style, fluid power) ----
// NOT_READY: after boot until the first valid control word; ACTIVE: tracks the force setpoint; HOLD: holds
// the force it had when it entered HOLD (valves blocked); FAULT_HOLD: as HOLD, entered by a fault, left only
// by a fault reset once the cause is gone; FAULT_DISABLED: hydraulic fail-safe (pressure off, force decays to
// zero), left only by a fault reset once the cause is gone. See device_state_machine.hpp for the transitions.
enum class DeviceState : uint8_t {
  kNotReady = 0,
  kActive = 1,
  kHold = 2,
  kFaultHold = 3,
  kFaultDisabled = 4,
};
inline constexpr uint8_t kMaxDeviceStateCode = 4;

// Control word (RPDO1 bytes 0..1). Bits 0..3 are flags, bits 4..7 reserved (must be 0), bits 8..15 carry the
// gateway's command counter (increments with every new command sample, lets a node and a bus monitor tell a
// fresh command from a repeated one).
struct ControlWord {
  bool enable = false;       // bit 0: track the setpoint (with hold = 0): ACTIVE
  bool hold = false;         // bit 1: hold the present force: HOLD (takes effect on reception)
  bool fault_reset = false;  // bit 2: leave FAULT_HOLD / FAULT_DISABLED (if the cause is gone) to HOLD
  bool disable = false;      // bit 3: request the hydraulic fail-safe: FAULT_DISABLED
  uint8_t counter = 0;       // bits 8..15
  bool operator==(const ControlWord&) const = default;
};
uint16_t pack(const ControlWord& word);

// Status word (TPDO1 bytes 0..1). Bits 0..2 device state, bits 3..7 flags, bits 8..15 the counter of the
// last control word the node accepted.
struct StatusWord {
  DeviceState state = DeviceState::kNotReady;  // bits 0..2
  bool limited = false;        // bit 3: setpoint saturated or rate-limited in the last period
  bool fault_present = false;  // bit 4: a fault cause is active now
  bool pressure_low = false;   // bit 5: supply pressure lost
  bool stuck = false;          // bit 6: force does not follow the setpoint (stuck valve or piston)
  bool setpoint_rejected = false;  // bit 7: the last RPDO was rejected (out of range or malformed)
  uint8_t counter_echo = 0;    // bits 8..15
  bool operator==(const StatusWord&) const = default;
};
uint16_t pack(const StatusWord& word);

// ---- EMCY error codes (CiA 301 classes; 0xFFxx device specific) ----
namespace emcy {
inline constexpr uint16_t kNoError = 0x0000;            // error reset / no error
inline constexpr uint16_t kPdoLength = 0x8210;          // PDO not processed due to length error
inline constexpr uint16_t kLifeGuard = 0x8130;          // no RPDO for too many SYNC periods (node-side watchdog)
inline constexpr uint16_t kSetpointOutOfRange = 0xFF03; // RPDO setpoint beyond the node's force limit
inline constexpr uint16_t kPressureLoss = 0xFF01;       // supply pressure lost: FAULT_DISABLED
inline constexpr uint16_t kStuck = 0xFF02;              // force does not track: FAULT_HOLD
inline constexpr uint16_t kDisableRequested = 0xFF04;   // control word requested the fail-safe
}  // namespace emcy
// Error register bits (CiA 301 object 0x1001).
namespace error_register {
inline constexpr uint8_t kGeneric = 0x01;
inline constexpr uint8_t kCommunication = 0x10;
inline constexpr uint8_t kManufacturer = 0x80;
}  // namespace error_register

// ---- messages ----
struct NmtCommand {
  NmtCommandSpecifier command = NmtCommandSpecifier::kStart;
  uint8_t node_id = 0;  // 0 = all nodes
  bool operator==(const NmtCommand&) const = default;
};
struct Sync {
  uint8_t counter = 0;  // 0: no counter (DLC 0); else 1..240 (DLC 1)
  bool operator==(const Sync&) const = default;
};
struct Emergency {
  uint8_t node_id = 1;
  uint16_t error_code = emcy::kNoError;
  uint8_t error_register = 0;
  DeviceState device_state = DeviceState::kNotReady;
  uint8_t detail = 0;  // device specific, e.g. the RPDO DLC that was rejected
  bool operator==(const Emergency&) const = default;
};
struct Rpdo {
  uint8_t node_id = 1;
  ControlWord control;
  int32_t force_setpoint_N = 0;  // |.| <= kMaxWireForce_N
  bool operator==(const Rpdo&) const = default;
};
struct Tpdo {
  uint8_t node_id = 1;
  StatusWord status;
  int32_t force_N = 0;    // int24 on the wire
  int32_t stroke_um = 0;  // int24 on the wire
  bool operator==(const Tpdo&) const = default;
};
struct Heartbeat {
  uint8_t node_id = 1;
  NmtState state = NmtState::kBootUp;
  bool operator==(const Heartbeat&) const = default;
};

using Message = std::variant<NmtCommand, Sync, Emergency, Rpdo, Tpdo, Heartbeat>;

// ---- decoding ----
enum class DecodeError : uint8_t {
  kNone = 0,
  kExtendedFrame,      // 29-bit identifier: not part of this protocol
  kRemoteFrame,        // RTR: not used by this protocol
  kErrorFrame,         // controller error frame: classify with classify_error_frame()
  kUnknownCobId,       // identifier not in the table (or node id 0 in a per-node COB-ID)
  kWrongDlc,           // DLC differs from the frame's layout
  kUnknownNmtCommand,  // NMT command specifier not in NmtCommandSpecifier
  kInvalidNodeId,      // NMT addressed to a node id > 127
  kInvalidSyncCounter, // SYNC counter 0 or > 240
  kReservedBitsSet,    // a reserved bit or byte is not zero
  kInvalidDeviceState, // status word or EMCY carries a device state code > 4
  kInvalidNmtState,    // heartbeat state not in NmtState
  kForceOutOfRange,    // force setpoint beyond the limit
};
std::string_view to_string(DecodeError error);

struct DecodeLimits {
  // Largest accepted |force setpoint| in an RPDO (N). A gateway or node passes its own limit here.
  int32_t force_limit_N = kMaxWireForce_N;
};

struct DecodeResult {
  DecodeError error = DecodeError::kNone;
  std::string reason;  // empty when ok; otherwise what was wrong, with the identifier and DLC
  std::optional<Message> message;
  bool ok() const { return error == DecodeError::kNone; }
};

DecodeResult decode(const CanFrame& frame, const DecodeLimits& limits = {});

// ---- encoding ----
// Throws std::invalid_argument when the message cannot be represented (node id out of range, force or stroke
// beyond the wire range, SYNC counter > 240): callers clamp or reject before, nothing invalid reaches the bus.
CanFrame encode(const Message& message);

// Scaling between SI values and the wire integers (round to nearest, saturate at the wire range). NaN maps
// to 0 and sets *was_invalid; out of range saturates and sets *was_limited.
int32_t force_to_wire(double force_N, bool* was_limited = nullptr, bool* was_invalid = nullptr);
double force_from_wire(int32_t force_N);
int32_t stroke_to_wire(double stroke_m, bool* was_limited = nullptr);
double stroke_from_wire(int32_t stroke_um);

// Human-readable one-line description (for logs and health events).
// ---- acceptance filters (the kernel drops every other frame before it reaches the socket) ----
// The master's (actuator_gw): every COB-ID range of the protocol, so that it still sees and reports what
// does not belong there (another master's NMT, SYNC and RPDO1; TPDO1, heartbeat and EMCY of nodes it does not
// know; a protocol id with a wrong DLC): NMT 0x000, SYNC and EMCY 0x080-0x0FF, TPDO1 0x180-0x1FF,
// RPDO1 0x200-0x27F, heartbeat 0x700-0x77F. Ids outside them (a quarter of a random flood passes) never
// wake it and are not counted in its bus load.
std::vector<CanIdFilter> master_accept_filters();
// A node's (cylinder_sim, for the nodes it simulates): NMT 0x000, SYNC 0x080 and RPDO1 0x200 + node id of
// each, as a real node's controller filters.
std::vector<CanIdFilter> node_accept_filters(const std::vector<uint8_t>& node_ids);

std::string describe(const Message& message);
std::string describe(const CanFrame& frame);  // "0x181 [8] 01 02 ..."
std::string_view to_string(DeviceState state);
std::string_view to_string(NmtState state);

// ---- controller error frames (SocketCAN CAN_ERR_FLAG frames) ----
struct BusErrorReport {
  bool bus_off = false;
  bool restarted = false;
  bool controller_problem = false;  // rx/tx error warning or passive, buffer overflow
  bool error_passive = false;
  bool tx_timeout = false;
  bool lost_arbitration = false;
  bool protocol_violation = false;
  bool transceiver = false;
  bool no_ack = false;
  bool bus_error = false;
  std::string text;  // e.g. "bus-off; controller: rx passive"
};
// Interprets an error frame (frame.error set, frame.id = CAN_ERR_* class bits, data per linux/can/error.h).
BusErrorReport classify_error_frame(const CanFrame& frame);

}  // namespace hil::can
