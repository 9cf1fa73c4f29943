#pragma once
// CylinderSimLoop: the cylinder_sim process's loop, independent of DDS and of sockets: the configured
// cylinders as CylinderNodes (actuator_gw/cylinder_node.hpp) on their interfaces, the frames between them and
// the bus, and the faults asked for on system/fault (actuator_gw/cylinder_faults.hpp). The process
// (cylinder_sim_main.cpp) plugs SocketCAN in as the CanBus (actuator_gw/can_bus.hpp) and DDS through
// CylinderSimIo (actuator_gw/cylinder_sim_dds_io.hpp); the unit tests
// (tests/actuator_gw/cylinder_sim_loop_test.cpp) plug in an in-process bus and a simulated clock.
//
// Ports:
//   bus (CanBus, opened on interfaces(), in that order): frames in and out, transport errors, maintain()
//   CylinderSimIo, every call from the loop's thread:
//     in:  next_fault       system/fault (FaultCommand as FaultRequest), without waiting; a fault arriving
//                           must end the bus's receive wait
//     out: publish_health   system/health (source "cylinder_sim", host-clock stamp)
//          report_started   the "started" event (kStarted, stamp 0, as every process's)
//     clock and stop: now_s (CLOCK_MONOTONIC, seconds), stop_requested (SIGINT/SIGTERM)
//
// Lifecycle: construct with the configuration and the options (the nodes are made here: which cylinders,
// their dynamics and periods); open the bus on interfaces(); run(bus, io) once: every node powers on (boot-up
// heartbeat), "started" is reported, then iterations until the stop or duration_s; returns the summary. The
// caller reports kFinished with CylinderSimSummary::to_json().
//
// Rules (each one tested in cylinder_sim_loop_test.cpp):
//   nodes     Every cylinder of the configuration on the selected interfaces (--interface; all when none is
//             given; none selected: std::invalid_argument), in the configuration's order. Time constant and
//             rate limit: the options' when given, else the cylinder's; the control period advanced per SYNC:
//             the options', else the file's, else 10 ms.
//   stepping  One iteration: wait for frames at most kPollWait (a frame or a fault command ends it), read the
//             clock once; every received frame goes to every node of its interface (a SYNC advances each
//             one control period; a node answers with its TPDO1), transport errors are logged and the bus
//             maintained; every node's poll (heartbeats) and its due automatic clears; then the queued fault
//             commands; then every frame of the iteration goes out (one batch per interface).
//   faults    A FaultRequest resolved by resolve_cylinder_fault: not ours, nothing; rejected,
//             kFaultCommandRejected (WARNING) with its text; else per cylinder: "clear" clears every fault
//             kind and the pending automatic clears, kFaultCleared (INFO); a fault is set, kFaultInjected
//             (WARNING, "<name>: fault <kind>[ for <d> s]"), and with duration_s > 0 cleared again after
//             that long (kFaultCleared "<name>: fault duration over, cleared").
//   send      Frames the bus did not take are dropped (the bus counts them); logged at most once per second.
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/can_bus.hpp"
#include "actuator_gw/can_config.hpp"
#include "actuator_gw/cylinder_faults.hpp"
#include "idl/loop_timing.hpp"
#include "actuator_gw/cylinder_node.hpp"
#include "actuator_gw/frame_batch.hpp"
#include "actuator_gw/health_codes.hpp"

namespace hil::can {

struct CylinderSimOptions {
  std::vector<std::string> only_interfaces;  // simulate only the cylinders on these (empty: all)
  std::optional<double> control_period_s;    // default: the file's, else CanConfig::kDefaultControlPeriod_s
  std::optional<double> time_constant_s;     // default: each cylinder's
  std::optional<double> rate_limit_N_per_s;  // default: each cylinder's
  double stroke_m = 0.0;                     // reported in TPDO1 (stroke is not simulated)
  uint32_t rpdo_timeout_syncs = CylinderNodeConfig::kDefaultRpdoTimeoutSyncs;
  double duration_s = 0.0;                   // stop after this long (0: until the Io requests the stop)
};

// Longest wait for frames: the heartbeat resolution (heartbeats every 100 ms, consumer timeout 350 ms or
// more). Answers to frames and fault commands do not wait for it; 20 ms because an idle wake-up costs two
// system calls, ~0.2 ms in the user-mode guest, which the gateway on the same CPU needs.
inline constexpr int64_t kPollWaitNs = 20'000'000;

// A FaultCommand of system/fault (idl/hil_types.idl), as far as cylinder_sim reads it.
struct FaultRequest {
  std::string target;
  std::string kind;
  double duration_s = 0.0;  // > 0: cleared again after this long
};

class CylinderSimIo {
 public:
  virtual ~CylinderSimIo() = default;
  virtual std::optional<FaultRequest> next_fault() = 0;
  virtual void publish_health(const HealthReport& report) = 0;
  virtual void report_started(const std::string& text) = 0;
  virtual double now_s() = 0;
  virtual bool stop_requested() = 0;
};

struct CylinderSimSummary {
  uint64_t cylinders = 0, interfaces = 0;
  uint64_t frames_received = 0, frames_sent = 0, frames_dropped = 0;
  uint64_t faults_injected = 0, faults_cleared = 0, fault_commands_rejected = 0;
  uint64_t health_events = 0;  // published, "started" included
  hil::LoopTiming timing;  // as actuator_gw's (idl/loop_timing.hpp); work: iterations that received frames
  // The text of kFinished: {"cylinders":..,"interfaces":..,"frames_received":..,"frames_sent":..,
  // "frames_dropped":..,"faults_injected":..,"faults_cleared":..,"fault_commands_rejected":..,"health_events":..,
  // "wake_late_max_us":..,"wake_late_over_5ms":..,"work_max_us":..,"work_over_5ms":..}
  std::string to_json() const;
};

class CylinderSimLoop final {
 public:
  // std::invalid_argument when no configured cylinder sits on the selected interfaces; what CylinderNode
  // throws for an invalid cylinder.
  CylinderSimLoop(const CanConfig& config, CylinderSimOptions options);
  CylinderSimLoop(const CylinderSimLoop&) = delete;
  CylinderSimLoop& operator=(const CylinderSimLoop&) = delete;

  // The interfaces to open the bus on, in the configuration's order.
  const std::vector<std::string>& interfaces() const { return interfaces_; }
  std::size_t size() const { return nodes_.size(); }
  const CylinderNode& node(std::size_t i) const { return *nodes_.at(i).node; }
  std::size_t interface_of(std::size_t i) const { return nodes_.at(i).interface_index; }

  CylinderSimSummary run(CanBus& bus, CylinderSimIo& io);

 private:
  struct SimNode {
    std::unique_ptr<CylinderNode> node;
    std::size_t interface_index = 0;
    std::map<CylinderFault, double> clear_at_s;  // pending automatic clears
  };
  void health(CylinderSimIo& io, HealthSeverity severity, uint32_t code, const std::string& text);
  void apply_fault(CylinderSimIo& io, const FaultRequest& request);

  CylinderSimOptions options_;
  std::vector<std::string> interfaces_;
  std::vector<SimNode> nodes_;
  std::vector<std::string> names_;
  std::optional<FrameBatch> batch_;  // the frames of one iteration (made in run(), one per bus)
  CylinderSimSummary summary_;
};

}  // namespace hil::can
