#pragma once
// EstimatorLoop: the estimator process's protocol, independent of DDS: which frames and forces go into the
// state estimator, which estimates are published, and the health events about them. The process
// (estimator_main.cpp) plugs DDS in through EstimatorIo (estimator/estimator_dds_io.hpp); the unit tests
// (tests/estimator/estimator_loop_test.cpp) plug in a scripted Io with a simulated wall clock.
//
// Ports (EstimatorIo; every call comes from the loop's thread):
//   in:  next_sensor_frame   plant/sensors (SensorFrame, at the sensor rate; seq s is at s sensor periods)
//        next_actuator_state actuators/state (ActuatorState: the cylinders' measured forces)
//        next_command        mpc/command (ActuatorCommand; the plant applies them in ideal-actuator mode)
//        model_mismatch      model/info: the text of a mismatch with the estimator's model, once
//        now, stop_requested the wall clock of the waits, and the stop signal
//   out: publish_estimate    estimator/state (StateEstimate), once per control period
//        publish_health      system/health (HealthEvent, source "estimator"; codes in estimator/health_codes.hpp)
//
// Lifecycle: construct on a StateEstimator (owned by the caller, fresh: no frame added yet) and a configuration;
// run(io) once. It returns when a frame at or after max_duration_s has been handled, when the Io requests the
// stop, or at once after a model mismatch (a FATAL kHealthModelMismatch event; the caller exits with
// kExitModelMismatch and sends no summary). The caller reports kHealthStarted before and kHealthFinished
// (EstimatorSummary::to_json) after.
//
// Rules, in the order the loop applies them to every frame (each one tested in estimator_loop_test.cpp):
//   inputs   Before and after taking a frame, every queued actuators/state and mpc/command sample is taken
//            (drained) and checked (idl/sample_checks.hpp; commands against the force limits with plant_sim's
//            default tolerance 0): a rejected one gives kHealthInputRejected (the first and every 100th) and is
//            not an input. The input source: actuators/state with "actuators", mpc/command with "command";
//            with "auto" actuators/state as soon as one has been accepted, mpc/command until then.
//            With InputTiming::kArrival an input is stamped at its arrival instead (input_stamp): the frame
//            after the newest frame taken (actuators/state) or the control tick after it (mpc/command).
//            The input of the interval before frame s is the latest force stamped before the frame, or zero
//            when that is a command whose valid_until lies before the control tick of the interval (plant_sim's
//            expiry rule; estimator/force_history.hpp).
//   reject   A frame that fails its check (idl/sample_checks.hpp) gives kHealthFrameRejected (the first and
//            every 100th) and is skipped.
//   join     The first accepted frame with stamp > 0 (the loop was running: a restart), in lockstep
//            (input_wait_ms > 0): before anything else, mpc/command is read until its history has been quiet
//            for kJoinHistoryQuiet after the last arrival, or for kJoinWait without any, so that the ticks the
//            mpc has answered are known.
//   wait     Lockstep (input_wait_ms > 0, stamp > 0): the frame waits up to input_wait_ms for a force of its
//            control tick (stamped at the last tick before the frame) on the chosen source; a wait that times
//            out is counted (input_waits_timed_out) and the latest force is used.
//   gateways Several gateways (actuator_gw --interface; docs/actuator_gw.md, "Several gateways"): an
//            actuators/state sample that does not carry every cylinder is merged with the other gateways' of its
//            stamp (idl/actuator_state_merge.hpp); the merged force of the stamp is the input once every
//            cylinder not lost is in, or gateway_timeout_ms after its first part (the missing cylinders at
//            0 N, as plant_sim applies them; lost until carried again). Run it with plant_sim's
//            --gateway-timeout-s and an input wait longer than it. A sample carrying every cylinder: as before.
//   gap      A frame whose seq is beyond the next expected one: the lost frames are filled with all-invalid
//            frames carrying this frame's input (the estimator predicts over them); counted in lost_frames.
//            A frame whose seq is before the next expected one (old or duplicate) is dropped.
//   sensors  An invalid or non-finite reading is ignored (the model predicts it). The first lost frame or
//            invalid reading gives one kHealthSensorsInvalid; kRecoveryFrames fully valid frames in a row then
//            give kHealthSensorsValid (and the next fault a new kHealthSensorsInvalid).
//   estimate At every frame whose seq is a multiple of frames_per_estimate (sensor rate / control rate), an
//            estimate: StateEstimate with seq = the control tick (seq / frames_per_estimate), the frame's stamp.
//   outliers Readings down-weighted by the MHE's robust loss count as outliers; those of the first
//            kSettlingEstimates estimates (convergence from the initial guess) are counted apart and not
//            reported; later ones give kHealthOutliers at most once per kOutlierReportPeriod_s of stamps.
//   restart  Until the first estimate is published, an estimate whose stamp the mpc has answered already
//            (an accepted mpc/command stamped at or after it) is computed but not published (counted in
//            estimates_not_sent_after_join). The first published estimate with stamp > 0 gives
//            kHealthJoinedRunning. From then on every estimate is published.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "estimator/force_history.hpp"
#include "estimator/health_codes.hpp"
#include "estimator/state_estimator.hpp"
#include "idl/actuator_state_merge.hpp"
#include "idl/hil_types.h"

namespace hil::estimator {

enum class InputSource { kAuto, kActuators, kCommand };
// Which time a force input counts from (--input-timing; docs/estimator.md, "Real-time input timing").
enum class InputTiming {
  kStamp,    // its stamp (lockstep: the tick it answers)
  kArrival,  // when it arrived, on the plant's clock as far as the frames tell (real time): an actuators/state
             // from the frame after the newest frame received (plant_sim --force-update frame), an mpc/command
             // from the control tick after it (a real-time plant applies a command at the next tick), but the
             // command of frame 0 from 0 (plant_sim's start handshake applies it over tick 0)
};
// "auto" | "actuators" | "command"; std::invalid_argument otherwise.
InputSource parse_input_source(const std::string& name);

struct EstimatorLoopConfig {
  std::string method = "mhe";  // StateEstimate::method
  double control_rate_hz = 100.0;
  double sensor_rate_hz = 1000.0;
  double max_duration_s = 0.0;  // stop after the frame at this simulation time (0: until stopped)
  double input_wait_ms = 0.0;   // lockstep: the wait for a frame's force input (0: never wait; real time)
  InputSource input_source = InputSource::kAuto;
  InputTiming input_timing = InputTiming::kStamp;
  double gateway_timeout_ms = 0.0;  // several gateways (above): 0 = half of input_wait_ms (500 ms without a wait)
  std::vector<std::string> sensor_names;  // for the health texts; a sensor without a name is "#<index>"
  std::vector<double> force_max_N;        // n_inputs, the plant's force limits (mpc/command check)
};

// The loop's timing constants (see the rules above).
inline constexpr std::chrono::milliseconds kPollTimeout{100};    // longest wait for a frame between stop checks
inline constexpr uint64_t kReportEvery = 100;                    // rejected samples: one event per this many
inline constexpr double kForceLimitTolerance = 0.0;              // relative; plant_sim's default --limit-tolerance
inline constexpr double kOutlierReportPeriod_s = 0.1;            // at most one kHealthOutliers per this much sim time
inline constexpr uint64_t kSettlingEstimates = 20;               // estimates whose outliers are not reported
// Joining a running lockstep loop: how long to wait for the mpc's commands (another participant, whose discovery
// can lag the plant's by seconds on a loaded machine), and the quiet time that ends their history.
inline constexpr std::chrono::seconds kJoinWait{20};
inline constexpr std::chrono::milliseconds kJoinHistoryQuiet{100};
inline constexpr uint64_t kRecoveryFrames = 100;                 // fully valid frames that end a dropout

// What the loop needs from the outside (see the port list above). Waiting calls take a timeout; 0: do not wait.
class EstimatorIo {
 public:
  virtual ~EstimatorIo() = default;
  virtual bool next_sensor_frame(hil::msg::SensorFrame& frame, std::chrono::nanoseconds timeout) = 0;
  virtual bool next_actuator_state(hil::msg::ActuatorState& state, std::chrono::nanoseconds timeout) = 0;
  virtual bool next_command(hil::msg::ActuatorCommand& command, std::chrono::nanoseconds timeout) = 0;
  // Without waiting: the text of a mismatch between the plant's model/info and the estimator's model, once.
  virtual std::optional<std::string> model_mismatch() = 0;
  virtual void publish_estimate(const hil::msg::StateEstimate& estimate) = 0;
  // Publishes and logs the event (the DDS Io through hil::dds::HealthReporter).
  virtual void publish_health(const hil::msg::HealthEvent& event) = 0;
  virtual std::chrono::steady_clock::time_point now() = 0;
  virtual bool stop_requested() = 0;
};

struct EstimatorSummary {
  enum class End { kStopped, kDuration, kModelMismatch };
  End end = End::kStopped;
  uint64_t estimates = 0;            // published
  uint64_t estimates_made = 0;       // computed (published or not)
  uint64_t frames_rejected = 0;
  uint64_t inputs_rejected = 0;
  uint64_t input_waits_timed_out = 0;
  uint64_t estimates_not_sent_after_join = 0;
  uint64_t outliers = 0;
  uint64_t outliers_while_settling = 0;
  uint64_t invalid_readings = 0;
  uint64_t lost_frames = 0;
  // The text of kHealthFinished: {"estimates":..,"frames_rejected":..,"inputs_rejected":..,
  // "input_waits_timed_out":..,"estimates_not_sent_after_join":..,"outliers":..,"outliers_while_settling":..,
  // "invalid_readings":..,"lost_frames":..}
  std::string to_json() const;
};

class EstimatorLoop final {
 public:
  // Throws std::invalid_argument when the sensor rate is not a whole multiple of the control rate, the force
  // limits do not match the estimator's model, or input_wait_ms < 0.
  EstimatorLoop(StateEstimator& estimator, EstimatorLoopConfig config);
  EstimatorLoop(const EstimatorLoop&) = delete;
  EstimatorLoop& operator=(const EstimatorLoop&) = delete;

  EstimatorSummary run(EstimatorIo& io);

  // sensor_rate_hz / control_rate_hz; std::invalid_argument unless a whole number >= 1.
  static int frames_per_estimate(double sensor_rate_hz, double control_rate_hz);
  int frames_per_estimate() const { return frames_per_estimate_; }
  uint64_t control_period_ns() const { return control_period_ns_; }

 private:
  void health(EstimatorIo& io, uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code, const std::string& text);
  void reject(EstimatorIo& io, uint64_t& count, uint64_t stamp_ns, uint32_t code, const std::string& what);
  void accept_state(EstimatorIo& io, const hil::msg::ActuatorState& state);
  void accept_command(EstimatorIo& io, const hil::msg::ActuatorCommand& command);
  void drain_inputs(EstimatorIo& io);
  void join_running_loop(EstimatorIo& io, const hil::msg::SensorFrame& frame);
  void wait_for_input(EstimatorIo& io, bool use_measured, uint64_t tick_ns);
  // One accepted frame (after the join and the input wait); false when it was not an estimate that may end
  // the run (a duplicate, or an estimate not sent after a restart).
  bool handle_frame(EstimatorIo& io, const hil::msg::SensorFrame& frame, const Eigen::VectorXd& u_N);
  void update_sensor_health(EstimatorIo& io, const hil::msg::SensorFrame& frame, int n_invalid, int first_invalid);
  bool estimate_and_publish(EstimatorIo& io, const hil::msg::SensorFrame& frame);
  std::string sensor_name(int i) const;

  StateEstimator& estimator_;
  EstimatorLoopConfig config_;
  int n_sensors_ = 0;
  int n_inputs_ = 0;
  int frames_per_estimate_ = 1;
  uint64_t control_period_ns_ = 0;
  uint64_t sensor_period_ns_ = 0;
  std::chrono::microseconds input_wait_{0};

  // The state of one run.
  EstimatorSummary summary_;
  ForceHistory measured_, commanded_;
  uint64_t newest_frame_ns_ = 0;  // stamp of the newest frame taken (InputTiming::kArrival)
  std::optional<uint64_t> newest_answered_ns_;  // the newest accepted command's own stamp (restart, join)
  // The stamp an input counts from (InputTiming): its own, or its arrival on the frames' clock.
  uint64_t input_stamp(uint64_t stamp_ns, bool command) const;
  // Partial actuators/state of several gateways: merged by stamp, or by cylinder with InputTiming::kArrival
  // (real time: the gateways' stamps differ), as plant_sim merges (idl/actuator_state_merge.hpp).
  std::optional<hil::dds::PartialStateMerge> merger_;
  void take_merged(EstimatorIo& io);
  bool have_seq_ = false;       // a frame has been added
  uint64_t next_seq_ = 0;       // the seq expected next
  uint64_t first_frame_seq_ = 0;
  bool published_any_ = false;  // restart rule
  bool degraded_ = false;       // sensors rule: between kHealthSensorsInvalid and kHealthSensorsValid
  uint64_t valid_run_ = 0;
  bool any_outlier_report_ = false;
  uint64_t last_outlier_report_ns_ = 0;
};

}  // namespace hil::estimator
