#pragma once
// The gateway's logic between actuator commands and the CAN bus, pure: no sockets, no DDS, no clock.
//
// The actuator_gw process owns one Gateway and feeds it; a test can drive it alone. Times are monotonic
// nanoseconds (now_ns) given by the caller; command stamps are simulation time (ActuatorCommand).
//
// Inputs                                    Outputs
//   on_command(sample, now)                   frames to send (OutgoingFrame: interface index + frame)
//   on_frame(received frame, now)             take_state(): the cylinders' measured force, stroke, status
//   on_link(interface, up, now)               take_health(): health reports (codes in health_codes.hpp)
//   tick(now) once per control period          bus_load_percent(interface)
//
// Lifecycle: start() returns NMT "start" for every configured node (one frame per node); started_text() is
// the text of the process's "started" event after it (actuator_gw/gateway_loop.hpp). Then every control
// period tick() returns, per interface, one RPDO1 per cylinder followed by one SYNC (the nodes apply the
// setpoints at the SYNC and answer with their TPDO1). In lockstep (sync_on_command) the RPDOs and SYNC are
// returned by on_command() for every accepted sample instead, and tick() only runs the watchdogs.
//
// Safety rules (what reaches the bus):
//   - a command is applied only while it is valid: its length equals the number of cylinders, all values
//     are finite, and now (simulation time, = the sample's stamp plus the monotonic time since it arrived)
//     is not past valid_until_ns. Otherwise every cylinder gets RPDO1 with hold = 1 (HOLD acts on reception),
//     so the watchdog puts all cylinders into HOLD within one control period past valid_until;
//   - forces beyond a cylinder's force_max_N are clamped to it (health event kCommandClamped); a rejected
//     sample (kCommandRejected) leaves the previous one in force until it too goes stale;
//   - when an interface goes down, its cylinders get nothing; when it comes back, they stay in HOLD until a
//     command arrives that was received after the recovery (no stale command is ever sent), and the nodes
//     of that interface get NMT start again. "After the recovery" means received after it AND stamped later
//     than both the newest command known at recovery and the simulation time then (a sample that was still
//     queued in DDS is not fresh);
//   - health events are few: per-cylinder losses and recoveries of one tick are aggregated into one event,
//     repeated kinds are rate-limited (health_repeat_s), bus load goes out every bus_load_report_s
//     (system/health keeps all samples, so a flood would fill every recorder and block writers);
//   - frames that do not decode, or decode but are not expected (a node that is not configured, a second
//     master sending RPDO/SYNC/NMT), only produce a health event; nothing else changes.
//
// ActuatorState status octet per cylinder (idl/actuator_status.hpp): bits 0..2 the node's device state
// (DeviceState code), bit 6 kStatusNodeLost (heartbeat lost), bit 7 kStatusNoFeedback (no TPDO answered the
// last SYNC; force and stroke are the last known values).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/can_config.hpp"
#include "actuator_gw/health_codes.hpp"
#include "actuator_gw/can_bus.hpp"
#include "idl/actuator_status.hpp"
#include "idl/command_expiry.hpp"

namespace hil::can {

// The ActuatorState status octet is defined with the topic (idl/actuator_status.hpp).
using hil::dds::kStatusNodeLost;
using hil::dds::kStatusNoFeedback;
static_assert(static_cast<uint8_t>(DeviceState::kFaultHold) == hil::dds::kDeviceFaultHold &&
                  static_cast<uint8_t>(DeviceState::kFaultDisabled) == hil::dds::kDeviceFaultDisabled &&
                  kMaxDeviceStateCode == hil::dds::kMaxDeviceState,
              "device state codes of the CAN protocol and of ActuatorState.status must agree");

struct GatewayOptions {
  static constexpr double kDefaultHeartbeatTimeoutFactor = 3.5;  // x heartbeat period
  static constexpr uint32_t kDefaultTpdoMissingPeriods = 3;
  static constexpr double kDefaultBusLoadWindow_s = 1.0;
  static constexpr double kDefaultBusLoadReport_s = 10.0;
  static constexpr double kDefaultLockstepTimeout_s = 1.0;
  static constexpr double kDefaultHealthRepeat_s = 1.0;

  double control_period_s = CanConfig::kDefaultControlPeriod_s;
  double heartbeat_timeout_s = kDefaultHeartbeatTimeoutFactor * CanConfig::kDefaultHeartbeatPeriod_s;
  uint32_t tpdo_missing_periods = kDefaultTpdoMissingPeriods;
  double bus_load_window_s = kDefaultBusLoadWindow_s;   // bus load averaged over this window
  double bus_load_report_s = kDefaultBusLoadReport_s;   // ... and published as a health event this often
  bool sync_on_command = false;                          // lockstep: one SYNC per command sample
  double lockstep_timeout_s = kDefaultLockstepTimeout_s; // lockstep: HOLD when no command for this long
  double health_repeat_s = kDefaultHealthRepeat_s;       // the same event (code, subject) at most once per this
  // Lockstep: actuators/state goes out once every cylinder that can answer did (not those on a downed
  // interface, nor those already reported without TPDO or heartbeat), or feedback_timeout_s after the SYNC
  // with the missing ones flagged (0: no timeout, wait for them). Without it a silent cylinder would stall
  // the lockstep loop (plant_sim waits for this state before its next tick).
  double feedback_timeout_s = 0.0;
};

struct CommandSample {
  uint64_t stamp_ns = 0;
  uint64_t seq = 0;
  std::vector<double> force_N;
  uint64_t valid_until_ns = 0;
  // The mpc's next planned inputs (ActuatorCommand::plan_force_N): rows of force_N's length, row j planned for
  // the (j+1)-th period after the command's; applied while no newer command came (idl/command_expiry.hpp).
  std::vector<double> plan_force_N;
  uint64_t plan_step_ns = 0;
  // CLOCK_REALTIME (ns, 0: unknown) when the mpc wrote the sample and when this host's DDS receive thread got
  // it (the reader's SampleInfo); the RPDO log's transit columns (docs/actuator_gw.md, "RPDO log").
  int64_t source_realtime_ns = 0, reception_realtime_ns = 0;
  // Not empty: the sample was rejected before it reached the Gateway (a gateway of one interface group,
  // actuator_gw/cylinder_group.hpp: a command of the wrong width); on_command reports this as kCommandRejected.
  std::string rejected;
};

struct StateSample {
  uint64_t stamp_ns = 0;  // simulation time of the command in force at the SYNC (or its estimate when holding)
  uint64_t seq = 0;       // the command's seq at that SYNC
  uint64_t sync_index = 0;
  std::vector<double> force_N;
  std::vector<double> stroke_m;
  std::vector<uint8_t> status;
  bool complete = false;  // every cylinder answered this SYNC
};

class Gateway final {
 public:
  Gateway(CanConfig config, GatewayOptions options);

  const CanConfig& config() const { return config_; }
  const std::vector<std::string>& interfaces() const { return interfaces_; }
  std::size_t cylinder_count() const { return cylinders_.size(); }

  std::vector<OutgoingFrame> start(int64_t now_ns);
  // "actuator_gw started: N cylinders on M interface(s); NMT start sent"
  std::string started_text() const;
  std::vector<OutgoingFrame> on_command(const CommandSample& sample, int64_t now_ns);
  std::vector<OutgoingFrame> on_frame(const ReceivedFrame& frame, int64_t now_ns);
  std::vector<OutgoingFrame> on_link(std::size_t interface_index, bool up, int64_t now_ns);
  void on_transport_error(const TransportError& error, int64_t now_ns);
  // Frames the transport did not take (error says why); totals are the interface's counters so far.
  // Reported as kTxDropped (WARNING), at most once per health_repeat_s per interface.
  void on_tx_dropped(const TransportError& error, std::size_t dropped, const TxStats& totals, int64_t now_ns);
  // The periodic loop lost whole control periods (TickSchedule::advance); kPeriodsMissed (WARNING),
  // at most once per health_repeat_s.
  void on_missed_periods(uint64_t missed, uint64_t missed_total, int64_t late_ns, int64_t now_ns);
  std::vector<OutgoingFrame> tick(int64_t now_ns);

  // The state after the last SYNC, once all cylinders answered or the next tick came; empty otherwise.
  std::optional<StateSample> take_state();
  std::vector<HealthReport> take_health();

  double bus_load_percent(std::size_t interface_index) const { return ifaces_.at(interface_index).load_percent; }
  bool command_valid() const { return command_valid_; }
  // Periods whose RPDOs carried one of the command's planned inputs, not its first (the next command was late).
  uint64_t planned_input_periods() const { return planned_input_periods_; }
  bool holding(std::size_t cylinder) const { return cylinders_.at(cylinder).holding; }
  uint64_t sync_count() const { return sync_index_; }
  // (stamp_ns, seq) of the newest command whose setpoints an RPDO set carried (for the end-to-end latency:
  // the caller notes when that set went onto the bus); nullopt before the first.
  struct Carried {
    uint64_t stamp_ns = 0;
    uint64_t seq = 0;
    bool operator==(const Carried&) const = default;
  };
  std::optional<Carried> carried_command() const { return carried_; }
  uint64_t rejected_frames() const { return rejected_frames_; }

 private:
  struct Cylinder {
    CylinderSpec spec;
    std::size_t interface_index = 0;
    int32_t force_limit_N = 0;
    double force_N = 0.0;
    double stroke_m = 0.0;
    uint8_t device_state = 0;
    bool answered = false;       // TPDO since the last SYNC
    uint32_t periods_without_tpdo = 0;
    bool tpdo_missing_reported = false;
    int64_t last_heartbeat_ns = 0;
    bool heartbeat_lost = false;
    bool holding = true;
    bool in_fault = false;
  };
  struct Iface {
    std::string name;
    bool up = true;
    bool fresh_command_required = false;
    int64_t recovered_ns = 0;
    uint64_t recovered_stamp_ns = 0;  // newest command stamp known at recovery
    uint64_t recovered_sim_ns = 0;    // estimated simulation time at recovery
    uint8_t sync_counter = 0;
    uint64_t window_bits = 0;
    int64_t window_start_ns = 0;
    double load_percent = 0.0;
    int64_t last_report_ns = 0;
  };

  std::vector<OutgoingFrame> period_frames(int64_t now_ns);
  bool evaluate_command(int64_t now_ns);
  void publish_pending_state();
  void report(HealthSeverity severity, uint32_t code, const std::string& subject, const std::string& text,
              int64_t now_ns, const std::vector<std::string>& actuators = {});
  void count_bits(std::size_t iface, const CanFrame& f) { ifaces_[iface].window_bits += frame_bits_on_wire(f); }
  std::optional<std::size_t> cylinder_of(std::size_t iface, uint8_t node) const;
  std::vector<OutgoingFrame> nmt_start(std::size_t iface);

  CanConfig config_;
  GatewayOptions options_;
  std::vector<std::string> interfaces_;
  std::vector<Iface> ifaces_;
  std::vector<Cylinder> cylinders_;

  bool have_command_ = false;
  CommandSample command_;
  int64_t command_received_ns_ = 0;
  uint8_t command_counter_ = 0;
  bool command_valid_ = false;
  std::size_t command_input_ = 0;  // idl/command_expiry.hpp's command_input_at: 0 force_N, j plan row j-1
  // The command's planned rows (on_command took only whole rows, each with a step > 0).
  std::size_t plan_rows() const { return command_.plan_force_N.size() / cylinders_.size(); }
  uint64_t planned_input_periods_ = 0;
  bool stale_reported_ = false;
  bool started_ = false;
  int64_t start_ns_ = 0;

  uint64_t sync_index_ = 0;
  bool state_pending_ = false;
  int64_t last_sync_ns_ = 0;
  bool feedback_complete() const;
  StateSample pending_;
  std::optional<StateSample> ready_;
  std::vector<HealthReport> health_;
  struct Repeat {
    uint32_t code;
    std::string subject;
    int64_t last_ns;
    uint64_t suppressed;
  };
  std::vector<Repeat> repeats_;
  uint64_t rejected_frames_ = 0;
  std::optional<Carried> carried_;
  CylinderList restored_heartbeat_, restored_tpdo_, booted_;  // aggregated into one event per tick
};

}  // namespace hil::can
