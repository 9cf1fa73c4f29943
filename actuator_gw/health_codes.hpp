#pragma once
// HealthEvent codes published on system/health by actuator_gw and cylinder_sim (source "actuator_gw",
// "cylinder_sim"). The README section of actuator_gw lists them with their severities.
#include <cstdint>
#include <string>
#include <vector>

namespace hil::can {

enum class HealthSeverity : uint8_t { kInfo, kWarning, kError, kFatal };  // = hil::msg::Severity order

namespace health {
inline constexpr uint32_t kBusLoad = 800;           // INFO: "bus_load <iface> <percent> %" once per window
inline constexpr uint32_t kCommandRejected = 801;   // ERROR: wrong length, NaN/inf, valid_until before stamp
inline constexpr uint32_t kCommandClamped = 802;    // WARNING: a force beyond force_max_N was clamped
inline constexpr uint32_t kCommandStale = 803;      // ERROR: watchdog: past valid_until or none yet; all HOLD
inline constexpr uint32_t kCommandResumed = 804;    // INFO: fresh commands again, cylinders enabled
inline constexpr uint32_t kHeartbeatLost = 805;     // ERROR: no heartbeat within the consumer timeout
inline constexpr uint32_t kHeartbeatRestored = 806; // INFO
inline constexpr uint32_t kEmergency = 807;         // ERROR (WARNING for rejected setpoints), INFO for reset
inline constexpr uint32_t kMalformedFrame = 808;    // WARNING: a frame that does not decode; ignored
inline constexpr uint32_t kForeignFrame = 809;      // WARNING: valid frame not expected (unknown node, other master)
inline constexpr uint32_t kBusError = 810;          // ERROR bus-off / WARNING controller problems, restarts
inline constexpr uint32_t kLinkDown = 811;          // ERROR: interface down; its cylinders get nothing
inline constexpr uint32_t kLinkUp = 812;            // WARNING: back up; HOLD until a fresh command
inline constexpr uint32_t kTpdoMissing = 813;       // ERROR: no TPDO for some periods
inline constexpr uint32_t kNodeFault = 814;         // ERROR: a node reports FAULT_HOLD / FAULT_DISABLED
inline constexpr uint32_t kTransportError = 815;    // ERROR: send or receive failed
inline constexpr uint32_t kNodeBoot = 816;          // WARNING: boot-up heartbeat (node restarted); NMT start sent
inline constexpr uint32_t kStarted = 817;           // INFO: gateway / simulator started
inline constexpr uint32_t kTxDropped = 818;         // WARNING: frames dropped at send (ENOBUFS: tx queue full, or other), with counts
inline constexpr uint32_t kTxQueueShort = 819;      // WARNING: an interface's txqueuelen is below a period's burst x 2 and could not be raised
inline constexpr uint32_t kFaultInjected = 820;     // WARNING (cylinder_sim): fault injected via system/fault
inline constexpr uint32_t kFaultCleared = 821;      // INFO (cylinder_sim)
inline constexpr uint32_t kFaultCommandRejected = 822;  // WARNING: unknown fault kind or target
inline constexpr uint32_t kPeriodsMissed = 823;     // WARNING: the periodic loop lost whole control periods (skipped, counted)
}  // namespace health

struct HealthReport {
  HealthSeverity severity = HealthSeverity::kInfo;
  uint32_t code = 0;
  std::string text;
  std::vector<std::string> actuators{};  // the cylinders it is about (HealthEvent::actuators), building-file names
};

// Cylinders gathered for one aggregated event: "A01 (node 1 on vcan0), A02 (...)" and the bare names.
struct CylinderList {
  std::string text;
  std::vector<std::string> names;
  void add(const std::string& name, const std::string& detail = "") {
    text += (text.empty() ? "" : ", ") + name + (detail.empty() ? "" : " (" + detail + ")");
    names.push_back(name);
  }
  bool empty() const { return names.empty(); }
  void clear() { text.clear(); names.clear(); }
};

}  // namespace hil::can
