#pragma once
// The registry: every health code, exit code and fault kind of the testbench, in one place.
//
// Health codes are published on system/health (idl/hil_types.idl HealthEvent::code). Each process names its
// codes through the constants below (hil::codes::<source>); the tables after them give each code its name
// ("<source>.<what>", the name a scenario may use: `code = "actuator_gw.link_down"`), its severity (the most
// severe it is raised with; the meaning says when it is raised lower), its source and its meaning.
// The build writes the tables as JSON (build/share/hil/registry.json, read by the launcher and the report)
// and docs/registry.md is the same tables as Markdown (hil-registry --markdown; registry_test keeps the page
// current). Exit codes mean the same in every executable. Fault kinds are what a scenario's [[fault]] may
// name, with the component that performs them and what their target is.
//
// Numbering: 800-899 actuator_gw and cylinder_sim, 5000-5999 plant_sim, 6000-6999 estimator, 7000-7999 mpc,
// 9000-9999 the DDS layer (any process). A new code gets the next free number of its block and a row below.
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string_view>

namespace hil::codes {

namespace actuator_gw {  // actuator_gw and cylinder_sim (sources "actuator_gw", "cylinder_sim")
inline constexpr uint32_t kBusLoad = 800;
inline constexpr uint32_t kCommandRejected = 801;
inline constexpr uint32_t kCommandClamped = 802;
inline constexpr uint32_t kCommandStale = 803;
inline constexpr uint32_t kCommandResumed = 804;
inline constexpr uint32_t kHeartbeatLost = 805;
inline constexpr uint32_t kHeartbeatRestored = 806;
inline constexpr uint32_t kEmergency = 807;
inline constexpr uint32_t kMalformedFrame = 808;
inline constexpr uint32_t kForeignFrame = 809;
inline constexpr uint32_t kBusError = 810;
inline constexpr uint32_t kLinkDown = 811;
inline constexpr uint32_t kLinkUp = 812;
inline constexpr uint32_t kTpdoMissing = 813;
inline constexpr uint32_t kNodeFault = 814;
inline constexpr uint32_t kTransportError = 815;
inline constexpr uint32_t kNodeBoot = 816;
inline constexpr uint32_t kStarted = 817;
inline constexpr uint32_t kTxDropped = 818;
inline constexpr uint32_t kTxQueueShort = 819;
inline constexpr uint32_t kFaultInjected = 820;
inline constexpr uint32_t kFaultCleared = 821;
inline constexpr uint32_t kFaultCommandRejected = 822;
inline constexpr uint32_t kPeriodsMissed = 823;
inline constexpr uint32_t kFinished = 824;
}  // namespace actuator_gw

namespace plant_sim {
inline constexpr uint32_t kHealthStarted = 5000;
inline constexpr uint32_t kHealthForceRejected = 5001;
inline constexpr uint32_t kHealthLockstepTimeout = 5002;
inline constexpr uint32_t kHealthFaultRejected = 5003;
inline constexpr uint32_t kHealthFaultApplied = 5004;
inline constexpr uint32_t kHealthLate = 5005;
inline constexpr uint32_t kHealthStartupTimeout = 5006;
inline constexpr uint32_t kHealthFinished = 5007;
inline constexpr uint32_t kHealthIntegratorFailed = 5008;
inline constexpr uint32_t kHealthCommandExpired = 5009;
inline constexpr uint32_t kHealthCommandResumed = 5010;
}  // namespace plant_sim

namespace estimator {
inline constexpr uint32_t kHealthStarted = 6000;
inline constexpr uint32_t kHealthFrameRejected = 6001;
inline constexpr uint32_t kHealthInputRejected = 6002;
inline constexpr uint32_t kHealthModelMismatch = 6003;
inline constexpr uint32_t kHealthFinished = 6004;
inline constexpr uint32_t kHealthOutliers = 6005;
inline constexpr uint32_t kHealthSensorsInvalid = 6006;
inline constexpr uint32_t kHealthSensorsValid = 6007;
inline constexpr uint32_t kHealthJoinedRunning = 6008;
inline constexpr uint32_t kHealthReadersMissing = 6009;
}  // namespace estimator

namespace mpc {
inline constexpr uint32_t kHealthMpcStarted = 7000;
inline constexpr uint32_t kHealthMpcBadState = 7001;
inline constexpr uint32_t kHealthMpcOverrun = 7002;
inline constexpr uint32_t kHealthMpcActuatorExcluded = 7003;
inline constexpr uint32_t kHealthMpcActuatorRestored = 7004;
inline constexpr uint32_t kHealthMpcShiftedPlan = 7005;
inline constexpr uint32_t kHealthMpcFinished = 7006;
inline constexpr uint32_t kHealthMpcBadActuatorState = 7007;
inline constexpr uint32_t kHealthMpcModelMismatch = 7008;
inline constexpr uint32_t kHealthMpcUnknownActuator = 7009;
inline constexpr uint32_t kHealthMpcStatesSkipped = 7010;
inline constexpr uint32_t kHealthMpcReadersMissing = 7011;
}  // namespace mpc

namespace dds {  // the DDS layer itself (idl/dds.hpp), any process
inline constexpr uint32_t kHealthWriterDenied = 9001;
inline constexpr uint32_t kHealthParticipantRejected = 9002;
}  // namespace dds

}  // namespace hil::codes

namespace hil::exit_code {
inline constexpr int kOk = 0;
inline constexpr int kFailure = 1;           // an unexpected runtime error (exception, DDS or I/O failure)
inline constexpr int kUsage = 2;             // a bad command line or a bad input file (building, scenario, ...)
inline constexpr int kModelMismatch = 3;     // model/info differs from the process's own model
inline constexpr int kIntegratorFailed = 4;  // plant_sim: SUNDIALS failed
inline constexpr int kPeersMissing = 5;      // the peers a process needs never matched within its timeout
}  // namespace hil::exit_code

namespace hil {
// A bad input file or value (a building file, a CAN configuration, ...): main exits with exit_code::kUsage
// when one escapes (hil::dds::run_process does so). model/building.hpp's BuildingError is one.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
}  // namespace hil

namespace hil::registry {

enum class Severity : uint8_t { kInfo, kWarning, kError, kFatal };  // = hil::msg::Severity order

struct HealthCodeInfo {
  uint32_t code;
  std::string_view name;  // "<source>.<what>"
  Severity severity;      // the most severe it is raised with
  std::string_view source;
  std::string_view meaning;
};

struct ExitCodeInfo {
  int code;
  std::string_view name;
  std::string_view meaning;
};

// Who carries a fault out, and what its `target` names.
enum class FaultPerformer : uint8_t { kLauncher, kPlantSim, kCylinderSim, kRogue, kFaultTarget };
struct FaultKindInfo {
  std::string_view kind;
  FaultPerformer performer;
  // What `target` must name: process (a [[process]] name), process_in_host (one on a [host.*] namespace),
  // can_interface (one of the scenario's CAN interfaces), plant_sim_sensor ("plant_sim" or
  // "plant_sim:SENSOR"), cylinder ("cylinder_sim", an actuator name "A03" or "cylinder_sim/A03"),
  // rogue_trigger (a hil-rogue's --on-fault name), fault_target (plant_sim_sensor or cylinder).
  std::string_view target;
  std::string_view params;  // the `parameters` it takes
  std::string_view meaning;
};

namespace c = hil::codes;
using S = Severity;

inline constexpr HealthCodeInfo kHealthCodes[] = {
    // actuator_gw / cylinder_sim
    {c::actuator_gw::kBusLoad, "actuator_gw.bus_load", S::kInfo, "actuator_gw",
     "\"bus_load <iface> <percent> %\" once per window: the bus load of each interface"},
    {c::actuator_gw::kCommandRejected, "actuator_gw.command_rejected", S::kError, "actuator_gw",
     "an mpc/command rejected: wrong length, NaN/inf, valid_until before its stamp, a plan not of whole finite rows"},
    {c::actuator_gw::kCommandClamped, "actuator_gw.command_clamped", S::kWarning, "actuator_gw",
     "a force beyond force_max_N was clamped before it reached the bus"},
    {c::actuator_gw::kCommandStale, "actuator_gw.command_stale", S::kError, "actuator_gw",
     "watchdog: the command is past its valid_until and its planned inputs (or none came yet); every cylinder in HOLD"},
    {c::actuator_gw::kCommandResumed, "actuator_gw.command_resumed", S::kInfo, "actuator_gw",
     "fresh commands again after 803; the cylinders are enabled"},
    {c::actuator_gw::kHeartbeatLost, "actuator_gw.heartbeat_lost", S::kError, "actuator_gw",
     "a node's heartbeat missed its consumer timeout"},
    {c::actuator_gw::kHeartbeatRestored, "actuator_gw.heartbeat_restored", S::kInfo, "actuator_gw",
     "a lost node's heartbeat is back"},
    {c::actuator_gw::kEmergency, "actuator_gw.emergency", S::kError, "actuator_gw",
     "an EMCY frame from a node (warning for a rejected setpoint, info for an error reset)"},
    {c::actuator_gw::kMalformedFrame, "actuator_gw.malformed_frame", S::kWarning, "actuator_gw",
     "a frame that does not decode; ignored"},
    {c::actuator_gw::kForeignFrame, "actuator_gw.foreign_frame", S::kWarning, "actuator_gw",
     "a valid frame that is not expected (unknown node, another master); ignored"},
    {c::actuator_gw::kBusError, "actuator_gw.bus_error", S::kError, "actuator_gw",
     "a CAN error frame: bus-off (error), controller problems and restarts (warning); rate-limited per "
     "interface and error class"},
    {c::actuator_gw::kLinkDown, "actuator_gw.link_down", S::kError, "actuator_gw",
     "an interface went down; its cylinders get nothing"},
    {c::actuator_gw::kLinkUp, "actuator_gw.link_up", S::kWarning, "actuator_gw",
     "an interface is back up; its cylinders HOLD until a fresh command"},
    {c::actuator_gw::kTpdoMissing, "actuator_gw.tpdo_missing", S::kError, "actuator_gw",
     "no TPDO from some cylinders for some periods"},
    {c::actuator_gw::kNodeFault, "actuator_gw.node_fault", S::kError, "actuator_gw",
     "a node reports FAULT_HOLD or FAULT_DISABLED"},
    {c::actuator_gw::kTransportError, "actuator_gw.transport_error", S::kError, "actuator_gw",
     "a send or receive on a CAN socket failed"},
    {c::actuator_gw::kNodeBoot, "actuator_gw.node_boot", S::kWarning, "actuator_gw",
     "a boot-up heartbeat (the node restarted); NMT start sent"},
    {c::actuator_gw::kStarted, "actuator_gw.started", S::kInfo, "actuator_gw",
     "the gateway (source actuator_gw) or the simulator (source cylinder_sim) started"},
    {c::actuator_gw::kTxDropped, "actuator_gw.tx_dropped", S::kWarning, "actuator_gw",
     "frames dropped at send (ENOBUFS: tx queue full, or another cause), with counts per interface"},
    {c::actuator_gw::kTxQueueShort, "actuator_gw.tx_queue_short", S::kWarning, "actuator_gw",
     "an interface's txqueuelen is below twice a period's burst and could not be raised"},
    {c::actuator_gw::kFaultInjected, "cylinder_sim.fault_injected", S::kWarning, "cylinder_sim",
     "a fault was injected through system/fault (an acknowledgement, not a detection)"},
    {c::actuator_gw::kFaultCleared, "cylinder_sim.fault_cleared", S::kInfo, "cylinder_sim",
     "an injected fault was cleared"},
    {c::actuator_gw::kFaultCommandRejected, "cylinder_sim.fault_rejected", S::kWarning, "cylinder_sim",
     "a FaultCommand with an unknown kind or target"},
    {c::actuator_gw::kPeriodsMissed, "actuator_gw.periods_missed", S::kWarning, "actuator_gw",
     "the periodic loop lost whole control periods (skipped, counted)"},
    {c::actuator_gw::kFinished, "actuator_gw.finished", S::kInfo, "actuator_gw",
     "the gateway (source actuator_gw) or the simulator (source cylinder_sim) ended; the text carries its "
     "summary JSON"},
    // plant_sim
    {c::plant_sim::kHealthStarted, "plant_sim.started", S::kInfo, "plant_sim", "model, mode and rates"},
    {c::plant_sim::kHealthForceRejected, "plant_sim.force_rejected", S::kError, "plant_sim",
     "a force vector failed its check (length, finite, limits); the previous forces are kept"},
    {c::plant_sim::kHealthLockstepTimeout, "plant_sim.lockstep_timeout", S::kWarning, "plant_sim",
     "no force input for a lockstep tick within the timeout"},
    {c::plant_sim::kHealthFaultRejected, "plant_sim.fault_rejected", S::kWarning, "plant_sim",
     "an invalid FaultCommand addressed to plant_sim"},
    {c::plant_sim::kHealthFaultApplied, "plant_sim.fault_applied", S::kInfo, "plant_sim",
     "a FaultCommand was applied (\"from t = ...\")"},
    {c::plant_sim::kHealthLate, "plant_sim.late", S::kWarning, "plant_sim",
     "real time: a tick published later than the lateness limit"},
    {c::plant_sim::kHealthStartupTimeout, "plant_sim.startup_timeout", S::kFatal, "plant_sim",
     "the peers never matched before tick 0: fatal in lockstep (exit 5), a warning in real time"},
    {c::plant_sim::kHealthFinished, "plant_sim.finished", S::kInfo, "plant_sim",
     "the run ended; the text carries the summary"},
    {c::plant_sim::kHealthIntegratorFailed, "plant_sim.integrator_failed", S::kFatal, "plant_sim",
     "SUNDIALS failed (exit 4)"},
    {c::plant_sim::kHealthCommandExpired, "plant_sim.command_expired", S::kError, "plant_sim",
     "the command in effect passed its valid_until with no newer valid one; forces are zero (the passive "
     "safe state) until a fresh one"},
    {c::plant_sim::kHealthCommandResumed, "plant_sim.command_resumed", S::kInfo, "plant_sim",
     "a fresh command after an expiry; its forces are applied again"},
    // estimator
    {c::estimator::kHealthStarted, "estimator.started", S::kInfo, "estimator",
     "method, model, window and input source"},
    {c::estimator::kHealthFrameRejected, "estimator.frame_rejected", S::kError, "estimator",
     "a plant/sensors frame failed its check (idl/sample_checks.hpp)"},
    {c::estimator::kHealthInputRejected, "estimator.input_rejected", S::kError, "estimator",
     "an actuators/state or mpc/command sample failed its check"},
    {c::estimator::kHealthModelMismatch, "estimator.model_mismatch", S::kFatal, "estimator",
     "model/info differs from the estimator's model; it exits with 3"},
    {c::estimator::kHealthFinished, "estimator.finished", S::kInfo, "estimator",
     "summary JSON (estimates, rejected frames and inputs)"},
    {c::estimator::kHealthOutliers, "estimator.outliers", S::kWarning, "estimator",
     "readings the MHE's robust loss down-weighted (spikes)"},
    {c::estimator::kHealthSensorsInvalid, "estimator.sensors_invalid", S::kWarning, "estimator",
     "readings flagged invalid, or lost frames (dropout)"},
    {c::estimator::kHealthSensorsValid, "estimator.sensors_valid", S::kInfo, "estimator",
     "every reading valid again for 100 frames"},
    {c::estimator::kHealthJoinedRunning, "estimator.joined_running", S::kWarning, "estimator",
     "started in a running loop (a restart): estimates resume at a later t"},
    {c::estimator::kHealthReadersMissing, "estimator.readers_missing", S::kWarning, "estimator",
     "fewer estimator/state readers than --wait-estimate-readers at start"},
    // mpc
    {c::mpc::kHealthMpcStarted, "mpc.started", S::kInfo, "mpc", "horizon, cost, model and solver"},
    {c::mpc::kHealthMpcBadState, "mpc.bad_state", S::kError, "mpc",
     "a state or estimate sample failed its check; not answered"},
    {c::mpc::kHealthMpcOverrun, "mpc.overrun", S::kWarning, "mpc", "a solve took longer than its budget"},
    {c::mpc::kHealthMpcActuatorExcluded, "mpc.actuator_excluded", S::kWarning, "mpc",
     "cylinders taken out of the problem (a fault reported by actuator_gw or their state)"},
    {c::mpc::kHealthMpcActuatorRestored, "mpc.actuator_restored", S::kInfo, "mpc",
     "excluded cylinders back in the problem"},
    {c::mpc::kHealthMpcShiftedPlan, "mpc.shifted_plan", S::kWarning, "mpc",
     "the solver's result was not finite: the previous plan, shifted, was sent"},
    {c::mpc::kHealthMpcFinished, "mpc.finished", S::kInfo, "mpc", "summary JSON (steps, solve times, overruns)"},
    {c::mpc::kHealthMpcBadActuatorState, "mpc.bad_actuator_state", S::kError, "mpc",
     "an actuators/state sample failed its check"},
    {c::mpc::kHealthMpcModelMismatch, "mpc.model_mismatch", S::kFatal, "mpc",
     "model/info differs from the mpc's model; it exits with 3"},
    {c::mpc::kHealthMpcUnknownActuator, "mpc.unknown_actuator", S::kWarning, "mpc",
     "a health event names an actuator this model does not have; ignored"},
    {c::mpc::kHealthMpcStatesSkipped, "mpc.states_skipped", S::kWarning, "mpc",
     "queued state samples skipped: the newest valid one is answered"},
    {c::mpc::kHealthMpcReadersMissing, "mpc.readers_missing", S::kWarning, "mpc",
     "fewer mpc/command readers than expected at start"},
    // DDS layer
    {c::dds::kHealthWriterDenied, "dds.writer_denied", S::kError, "dds",
     "DDS Security: the permissions refuse this writer (raised by any process, under its own source)"},
    {c::dds::kHealthParticipantRejected, "dds.participant_rejected", S::kError, "dds",
     "DDS Security: a remote participant failed authentication (raised by any process)"},
};

inline constexpr ExitCodeInfo kExitCodes[] = {
    {hil::exit_code::kOk, "ok", "the run or the command succeeded"},
    {hil::exit_code::kFailure, "failure", "an unexpected runtime error (exception, DDS or I/O failure)"},
    {hil::exit_code::kUsage, "usage",
     "a bad command line or a bad input file (building, scenario, configuration): the message says what and "
     "where; nothing was started"},
    {hil::exit_code::kModelMismatch, "model_mismatch", "model/info differs from the process's own model"},
    {hil::exit_code::kIntegratorFailed, "integrator_failed", "plant_sim: the SUNDIALS integrator failed"},
    {hil::exit_code::kPeersMissing, "peers_missing",
     "the peers a process needs never matched within its start-up timeout (plant_sim in lockstep, hil-rogue)"},
};

using P = FaultPerformer;
inline constexpr FaultKindInfo kFaultKinds[] = {
    {"kill", P::kLauncher, "process", "", "SIGKILL to the process; `restart` in the process spec restarts it"},
    {"sigstop", P::kLauncher, "process", "", "SIGSTOP for duration_s wall s, then SIGCONT (a frozen process)"},
    {"restart", P::kLauncher, "process", "", "SIGTERM, then the process is started again"},
    {"can_down", P::kLauncher, "can_interface", "", "`ip link set down` for duration_s (> 0) wall s"},
    {"can_error_frames", P::kLauncher, "can_interface", "[error_class, count]",
     "count (default 1) CAN error frames (CAN_ERR_FLAG | error_class, default 0x40 = bus-off), spread over "
     "duration_s"},
    {"can_flood", P::kLauncher, "can_interface", "[gap_ms, seed]",
     "seeded garbage frames every gap_ms (default 1; 0: as fast as the socket takes them) for duration_s"},
    {"command_loss", P::kLauncher, "process_in_host", "[loss_percent]",
     "that share (default 10 %) of the process's outgoing RTPS user-data packets dropped for duration_s"},
    {"sensor_bias", P::kPlantSim, "plant_sim_sensor", "[bias]", "a constant offset on the sensor(s)"},
    {"sensor_dropout", P::kPlantSim, "plant_sim_sensor", "[] or [probability]",
     "readings flagged invalid (every one, or at random with the probability)"},
    {"sensor_spike", P::kPlantSim, "plant_sim_sensor", "[amplitude, probability]", "random spikes"},
    {"sensor_stuck", P::kPlantSim, "plant_sim_sensor", "", "the reading holds its last value"},
    {"clear", P::kFaultTarget, "fault_target", "", "ends every fault of the target (plant_sim or cylinder_sim)"},
    {"stuck", P::kCylinderSim, "cylinder", "", "the cylinder's force freezes; it reports FAULT_HOLD (EMCY)"},
    {"pressure_loss", P::kCylinderSim, "cylinder", "", "the force decays to zero; FAULT_DISABLED (EMCY)"},
    {"silent", P::kCylinderSim, "cylinder", "",
     "the node sends nothing at all (no TPDO, heartbeat or EMCY) and keeps simulating"},
    {"burst", P::kRogue, "rogue_trigger", "", "a hil-rogue started with --on-fault TARGET sends its burst"},
};

inline std::span<const HealthCodeInfo> health_codes() { return kHealthCodes; }
inline std::span<const ExitCodeInfo> exit_codes() { return kExitCodes; }
inline std::span<const FaultKindInfo> fault_kinds() { return kFaultKinds; }

inline const HealthCodeInfo* find_health_code(uint32_t code) {
  for (const auto& h : kHealthCodes)
    if (h.code == code) return &h;
  return nullptr;
}
inline const HealthCodeInfo* find_health_code(std::string_view name) {
  for (const auto& h : kHealthCodes)
    if (h.name == name) return &h;
  return nullptr;
}

inline std::string_view severity_name(Severity s) {
  switch (s) {
    case Severity::kInfo: return "info";
    case Severity::kWarning: return "warning";
    case Severity::kError: return "error";
    case Severity::kFatal: return "fatal";
  }
  return "?";
}
inline std::string_view performer_name(FaultPerformer p) {
  switch (p) {
    case FaultPerformer::kLauncher: return "launcher";
    case FaultPerformer::kPlantSim: return "plant_sim";
    case FaultPerformer::kCylinderSim: return "cylinder_sim";
    case FaultPerformer::kRogue: return "hil-rogue";
    case FaultPerformer::kFaultTarget: return "the target (plant_sim or cylinder_sim)";
  }
  return "?";
}

}  // namespace hil::registry
