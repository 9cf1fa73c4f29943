#pragma once
// MpcLoop: the mpc process's logic between the topics and the controller (mpc/mpc_controller.hpp), without
// DDS. The process (mpc_main.cpp) plugs DDS in through MpcIo (mpc/mpc_dds_io.hpp); the tests plug in a fake
// (tests/mpc/mpc_loop_test.cpp). docs/mpc.md describes the process.
//
// Ports (MpcIo; every call comes from the loop's thread):
//   in:  model_info_mismatch  model/info (ModelInfo, transient local: it arrives whenever plant_sim runs)
//                             compared with the mpc's own model (matrix hash, sizes; idl/sample_checks.hpp):
//                             the text of a mismatch, once
//        next_actuator_state  actuators/state (ActuatorState: each cylinder's measured force and status)
//        next_actuator_health actuators/health (HealthEvent from actuator_gw; under DDS Security no other
//                             identity may publish it; system/health, which every process may, is not read)
//        next_state           estimator/state (StateEstimate), or with --state-source truth plant/truth as a
//                             StateEstimate with x only (a test mode, tagged in the log lines)
//   out: publish_command      mpc/command (ActuatorCommand: stamp = the state's stamp, seq 0, 1, ...,
//                             valid_until = stamp + 2 control periods)
//        publish_diagnostics  mpc/diagnostics (MpcDiagnostics: status 0 converged, 1 budget or iteration
//                             limit, 2 bad state)
//        publish_health       system/health (HealthEvent, source "mpc"; codes in mpc/health_codes.hpp)
//   clock and lifecycle: now (monotonic, for --idle-exit-s), stop_requested (SIGINT/SIGTERM),
//        flush_commands (wait until the readers have every command, before the end)
//
// Lifecycle: the caller builds the controller (the OCP's preparation happens before DDS), the loop and the
// Io, reports kHealthMpcStarted and waits for the mpc/command readers (start-up), then calls run(). run()
// calls poll() until io.stop_requested(), a stop condition (--duration-s reached, --idle-exit-s without a
// state) or a model mismatch, and returns the summary. At a mismatch it returns at once (summary
// model_mismatch: the caller reports it FATAL, kHealthMpcModelMismatch, and exits with kExitModelMismatch);
// otherwise it first flushes the commands, and the caller reports kHealthMpcFinished with the summary JSON
// (stamped last_answered_ns). One poll():
//   1. model/info, whenever it arrives (joining a running loop): a mismatch ends the run without a command
//      more;
//   2. actuator availability, from every queued actuators/state and actuators/health sample (below);
//   3. the state queue: waits up to 20 ms for a state, then drains the queue (below) and answers one sample.
//
// Rules:
//   Join: the first state answered may have any stamp (the mpc may start into a running loop); nothing is
//     assumed about the samples before it.
//   Answer once: a state whose stamp is <= the newest answered valid stamp is a duplicate or stale (a DDS
//     resend; a restarted estimator replaying ticks the mpc answered) and gets no command. A rejected sample
//     (wrong length, NaN; kHealthMpcBadState) is answered with the previous command and diagnostics status 2
//     (the plant may wait for this tick) but does not count as answered: a valid state of the same tick, or
//     any state after a bogus stamp far ahead, is still answered.
//   Queue: after a stall several states may be queued; only the newest valid one (by stamp) is answered
//     (a command for an older state would expire on arrival), the others are counted (skipped_states) and
//     reported (kHealthMpcStatesSkipped, the first five times and every 100th); every rejected sample of the
//     queue is still reported (kHealthMpcBadState), so a burst of bad samples is never hidden behind a good
//     one. With no valid sample in the queue the last one is answered (as a rejected sample).
//   Actuator availability: an actuator is in the problem when its newest valid actuators/state status is
//     healthy (not FAULT_HOLD / FAULT_DISABLED, heartbeat not lost; idl/actuator_status.hpp) and no
//     actuators/health event has reported it faulty since: an ERROR or FATAL event naming it in
//     HealthEvent::actuators takes it out, an INFO one brings it back; warnings and the mpc's own events
//     change nothing; an unknown name is reported (kHealthMpcUnknownActuator) and ignored. A malformed
//     actuators/state sample changes nothing (kHealthMpcBadActuatorState, the first time only; counted).
//     Several gateways (actuator_gw --interface; docs/actuator_gw.md, "Several gateways"): an entry marked not
//     carried (kStatusNotCarried) is another gateway's and changes nothing here; a cylinder that no sample has
//     carried for more than kStateStoppedPeriods control periods (simulation time) behind the newest
//     actuators/state stamp is out of the problem ("its gateway stopped"), with its measured force 0 N (the
//     plant applies 0 N to a cylinder without state, plant_sim/plant_dds_io.hpp), and back when carried
//     again. With one gateway of the whole building every sample carries every cylinder: nothing changes.
//     Each change is reported (kHealthMpcActuatorExcluded / kHealthMpcActuatorRestored, naming the
//     actuator) and handed to the controller, which commands an excluded actuator its measured force.
//   Measured forces: every valid actuators/state sample goes to the controller with its seq (the command
//     the cylinders applied; MpcController::set_measured_force, used only by the augmented prediction), and
//     a repeated command (rejected state) is recorded with it, so that its command numbers stay mpc/command's.
//   Overruns (solve over --solve-budget-ms) are reported the first five times and every 100th; a shifted
//     plan (non-finite solver result) every time.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "idl/hil_types.h"
#include "model/ph_model.hpp"
#include "mpc/health_codes.hpp"
#include "mpc/mpc_controller.hpp"

namespace hil::mpc {

class MpcIo {
 public:
  virtual ~MpcIo() = default;
  // Inputs; false when none is queued. Only next_state waits (up to `wait`; 0: not at all).
  // model/info compared with the mpc's model: nothing until it arrived, then the mismatch text (once) if any.
  virtual std::optional<std::string> model_info_mismatch() = 0;
  virtual bool next_actuator_state(hil::msg::ActuatorState& state) = 0;
  virtual bool next_actuator_health(hil::msg::HealthEvent& event) = 0;
  virtual bool next_state(hil::msg::StateEstimate& state, std::chrono::milliseconds wait) = 0;
  // Outputs.
  virtual void publish_command(const hil::msg::ActuatorCommand& command) = 0;
  virtual void publish_diagnostics(const hil::msg::MpcDiagnostics& diagnostics) = 0;
  virtual void publish_health(const hil::msg::HealthEvent& event) = 0;
  // Clock and lifecycle.
  virtual std::chrono::steady_clock::time_point now() = 0;
  virtual bool stop_requested() = 0;
  virtual void flush_commands() = 0;
};

struct MpcLoopConfig {
  double duration_s = 0.0;   // end after answering the state at this simulation time (0: run)
  double idle_exit_s = 0.0;  // end when no state arrived for this wall time, once one was answered (0: never)
  bool state_from_truth = false;  // states come from plant/truth (tagged in the log lines)
};

struct MpcSummary {
  uint64_t commands = 0;
  uint64_t overruns = 0;
  uint64_t bad_states = 0;
  uint64_t skipped_states = 0;
  uint64_t bad_actuator_states = 0;
  double solve_median_ms = 0.0;
  double solve_p99_ms = 0.0;
  uint64_t last_answered_ns = 0;  // the newest answered stamp (0: none), the stamp of kHealthMpcFinished
  // Set when run() ended on a model/info mismatch (the text): report kHealthMpcModelMismatch and exit with
  // kExitModelMismatch.
  std::optional<std::string> model_mismatch;
  // {"commands":..,"solve_median_ms":..,"solve_p99_ms":..,"overruns":..,"bad_states":..,"skipped_states":..,
  //  "bad_actuator_states":..}: the text of kHealthMpcFinished and the --json line.
  std::string to_json() const;
};

// A cylinder no actuators/state sample carried for more than this many control periods behind the newest
// sample's stamp is out of the problem (its gateway stopped; several gateways, above).
inline constexpr uint64_t kStateStoppedPeriods = 5;

class MpcLoop final {
 public:
  enum class Poll { kContinue, kDurationReached, kIdle, kModelMismatch };

  // The model and the controller (built from it) are the caller's and must outlive the loop. Throws
  // std::invalid_argument when the model does not name one actuator per controller input.
  MpcLoop(const hil::model::PhModel& model, MpcController& controller, MpcLoopConfig config);
  MpcLoop(const MpcLoop&) = delete;
  MpcLoop& operator=(const MpcLoop&) = delete;

  // The whole run (see the lifecycle above).
  MpcSummary run(MpcIo& io);
  // One pass: model/info, actuator availability, one answer to the state queue.
  Poll poll(MpcIo& io);

  MpcSummary summary() const;
  // in_problem()[i]: actuator i is in the problem (the last availability given to the controller).
  const std::vector<bool>& in_problem() const { return healthy_; }
  std::optional<uint64_t> last_answered_ns() const { return last_answered_; }

 private:
  struct Queued {
    uint64_t stamp;
    std::vector<double> x;
    std::optional<std::string> bad;  // why the sample is rejected (idl/sample_checks.hpp)
  };
  void health(MpcIo& io, uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code, const std::string& text,
              const std::vector<std::string>& actuators = {});
  void update_availability(MpcIo& io);
  bool take_state(MpcIo& io, std::chrono::milliseconds wait, Queued& out);
  void answer(MpcIo& io, const Queued& state);

  const hil::model::PhModel& model_;
  MpcController& controller_;
  MpcLoopConfig config_;
  std::size_t m_ = 0;
  uint64_t period_ns_ = 0;
  std::string mode_tag_;
  std::optional<std::string> mismatch_;
  // Availability: status_ok_ from actuators/state, reported_faulty_ from actuators/health, state_stopped_
  // from the stamps at which actuators/state last carried each cylinder, healthy_ all three.
  std::vector<bool> status_ok_, reported_faulty_, state_stopped_, healthy_;
  std::vector<uint64_t> last_carried_ns_;
  std::optional<uint64_t> newest_actuator_state_ns_;
  std::vector<std::string> why_out_;
  Eigen::VectorXd measured_;
  Eigen::VectorXd last_force_;
  std::optional<uint64_t> last_answered_;
  std::chrono::steady_clock::time_point last_state_wall_{};
  uint64_t seq_ = 0, overruns_ = 0, bad_states_ = 0, bad_actuator_states_ = 0, skipped_states_ = 0,
           skip_events_ = 0;
  std::vector<double> solve_ms_;
};

}  // namespace hil::mpc
