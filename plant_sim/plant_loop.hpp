#pragma once
// PlantLoop: the plant simulator's clock and protocol (docs/architecture.md, "Time model"), independent of DDS. The process
// (plant_sim_main.cpp) plugs DDS in through PlantIo; the benchmark and the tests plug in callbacks.
//
// Ticks and stamps. Control tick k is at t_k = k Tc (Tc = 1 / control rate, in integer nanoseconds); sensor
// frames come r = sensor rate / control rate times per tick (r must be an integer), frame j at j Tc / r,
// seq = j. PlantTruth k (stamp t_k, seq k) is published at tick k, after the sensor frame of t_k.
//
// Lockstep (plant_sim is the clock; deterministic):
//   tick k: apply faults received so far; publish SensorFrame(s) up to t_k and PlantTruth k;
//           wait for the force input whose stamp_ns == t_k (ActuatorCommand in ideal mode, ActuatorState in
//           CAN mode); inputs with another stamp are duplicates or stale and are ignored (so DDS retransmits
//           and duplicated answers are harmless: the first input for a stamp wins); every resend interval
//           without an answer, the frame of t_k is published again with the SAME seq and content (readers
//           must treat a repeated seq as a duplicate); after the lockstep timeout, a kHealthLockstepTimeout
//           event and the previous forces are held;
//           integrate to t_{k+1} with the accepted forces held, sampling the sensors at every frame time.
//   Nothing depends on the wall clock: the same seed, inputs and fault stamps give bit-identical PlantTruth
//   (lateness_s is 0 in lockstep). The process waits for its peers to match before tick 0 (in both modes;
//   plant_sim_main.cpp).
// Real time: every frame and tick is published at its absolute deadline (clock_nanosleep(CLOCK_MONOTONIC,
//   TIMER_ABSTIME) from the start); at tick k the newest force input received so far is applied (no waiting);
//   lateness = wall time of publication - deadline, in PlantTruth::lateness_s and in the summary.
// Forces are checked by plant_sim/force_input.hpp; a rejected vector gives kHealthForceRejected and the
// previous forces stay. Expiry (both modes): when a tick comes after the valid_until of the command in
// effect and no newer valid command has arrived (a frozen or dead mpc, a lockstep timeout), the forces go to
// zero, the passive safe state of an ideal actuator, with one kHealthCommandExpired event; the next accepted
// command applies again with a kHealthCommandResumed event. ActuatorState inputs (CAN mode) carry no expiry.
// Stop (both modes): PlantIo::stop_requested() (plant_sim: SIGINT or SIGTERM) is read after every tick's
//   PlantTruth and while a lockstep tick waits for its forces; the run then ends at that tick, as a run
//   whose duration ends there would (no timeout event for the tick it waited on), with summary.stopped.
// Lifecycle: construct (checks the rates), run() once. The process's "started" event (describe()) and its
// summary event are the process's (plant_sim_main.cpp, hil::dds::Process); the loop reports what happens
// during the run through PlantIo::publish_health, which also logs (the loop does not).
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "idl/hil_types.h"
#include "model/ph_model.hpp"
#include "plant_sim/force_input.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/sensors.hpp"

namespace hil::plant {

enum class TimeMode { kLockstep, kRealTime };
// The real-time start handshake in CAN mode: control periods the cylinders get to carry the first command once
// it has been seen and the force input is live (PlantConfig::realtime_start).
inline constexpr int kStartGracePeriods = 3;
enum class ActuatorSource { kIdeal, kCan };
// When a real-time force input takes effect (--force-update; docs/plant_sim.md, "When forces act").
enum class ForceUpdate {
  kTick,   // at the next control tick (zero-order hold over control periods: a DAC's update)
  kFrame,  // at the next sensor frame after it arrived (cylinders' measured forces act as they come)
};
// How the real-time clock starts (--realtime-start; docs/plant_sim.md, "Real-time start").
enum class RealtimeStart {
  kImmediate,   // t = 0 is the start of run()
  kFirstInput,  // t = 0 is the arrival of the first force input that carries a command (the start handshake)
};

struct PlantConfig {
  double control_rate_hz = 100.0;
  double sensor_rate_hz = 1000.0;
  double duration_s = 1.0;
  TimeMode mode = TimeMode::kLockstep;
  ActuatorSource actuators = ActuatorSource::kIdeal;
  uint64_t seed = 1;
  double lockstep_timeout_s = 2.0;
  // Lockstep: tick 0 waits up to max(this, lockstep_timeout_s) for its forces. Its answer includes the peers'
  // start-up (the mpc holds its first command until its readers have matched), so plant_sim sets it to
  // --startup-timeout-s.
  double first_tick_timeout_s = 0.0;
  double resend_interval_s = 0.2;
  // Real time, kFirstInput: frame 0 and truth 0 go out before the clock runs, frame 0 is re-sent (same seq)
  // every resend_interval_s, and the clock starts when the controller has answered: a force input that
  // carries a command (ForceInput::carries_command; it acts over tick 0, as in lockstep), or in CAN mode
  // kStartGracePeriods after a command was seen beside the force input (PlantIo::command_seen) and a force
  // input (a state) has arrived, at most first_tick_timeout_s after frame 0 (then a WARNING
  // kHealthStartupTimeout and the clock starts without it); in CAN mode frame 0 goes out only once a force input
  // has come (await_force_path). So a controller still setting up, or a gateway whose writer has not yet matched
  // this reader (discovery is asymmetric), does not cost the run its first periods.
  RealtimeStart realtime_start = RealtimeStart::kImmediate;
  // Real time: when a force input takes effect. kFrame: the newest input is also taken at every sensor frame of
  // a tick (after the frame went out on time) and acts from that frame on; lockstep is always kTick.
  ForceUpdate force_update = ForceUpdate::kTick;
  // Forces may exceed u_max by this fraction before rejection (measured cylinder forces carry noise).
  double limit_tolerance = 0.0;
  // Real time: a frame or tick later than this gives a kHealthLate event (rate-limited to one per second).
  // Half a 100 Hz period: on an idle machine p99 lateness is about 1.5 ms, and a 1 ms limit warned in 545 of
  // the soak's 600 seconds.
  double late_warning_s = 5e-3;
  // A progress line every this many simulated seconds (0 = none).
  double progress_every_s = 0.0;
};

// Who must be there before tick 0 (PlantDdsIo::await_peers, plant_sim/plant_dds_io.hpp; --wait-sensor-readers,
// --wait-truth-readers, --wait-fault-writers, --startup-timeout-s), besides one writer of the force input.
struct PlantPeers {
  int sensor_readers = 1;
  int truth_readers = 0;
  int fault_writers = 0;
  // Writers of the force input (mpc/command or actuators/state): several gateways (actuator_gw --interface)
  // are several writers of actuators/state (--wait-force-writers).
  int force_writers = 1;
  double timeout_s = 30.0;
};

// What the loop needs from the outside. All calls come from the loop's thread.
class PlantIo {
 public:
  virtual ~PlantIo() = default;
  virtual void publish_sensors(const hil::msg::SensorFrame& frame) = 0;
  virtual void publish_truth(const hil::msg::PlantTruth& truth) = 0;
  virtual void publish_health(const hil::msg::HealthEvent& event) = 0;
  // Next force input, waiting up to `timeout` (0: do not wait); false if none.
  virtual bool next_force_input(ForceInput& input, std::chrono::nanoseconds timeout) = 0;
  // Next fault command without waiting; false if none.
  virtual bool next_fault(hil::msg::FaultCommand& command) = 0;
  // True once the run should end early (a stop signal); read at every tick and while a tick waits.
  virtual bool stop_requested() { return false; }
  // True once a controller command has been seen although the force input is another topic (CAN mode:
  // actuators/state; plant_sim then also reads mpc/command for the real-time start handshake only).
  virtual bool command_seen() { return false; }
  // The smallest (reception - source) CLOCK_REALTIME of the force inputs taken (idl/dds.hpp,
  // Reader::min_clock_delta_ns); nullopt when none came or the input is not a DDS topic.
  virtual std::optional<int64_t> input_clock_delta_min_ns() { return std::nullopt; }
};

struct PlantSummary {
  uint64_t ticks = 0;
  uint64_t frames = 0;
  uint64_t frames_resent = 0;
  uint64_t forces_accepted = 0;
  uint64_t forces_within_tick = 0;  // accepted at a sensor frame inside a tick (ForceUpdate::kFrame)
  uint64_t forces_rejected = 0;
  uint64_t inputs_ignored = 0;   // duplicates, stale or future stamps
  uint64_t lockstep_timeouts = 0;
  uint64_t commands_expired = 0;  // expiries of the command in effect (each one an episode of zero forces)
  uint64_t faults_applied = 0;
  uint64_t faults_rejected = 0;
  double max_lateness_s = 0.0;
  double mean_lateness_s = 0.0;
  double simulated_s = 0.0;
  double wall_s = 0.0;
  double real_time_factor = 0.0;
  double initial_J = 0.0, final_J = 0.0, supplied_J = 0.0, dissipated_J = 0.0, external_J = 0.0;
  double energy_residual_J = 0.0;
  // Real time: CLOCK_REALTIME (ns) of simulation time 0, so that other hosts' wall-clock stamps can be put on
  // the simulation's axis (the report's end-to-end latency); 0 in lockstep.
  int64_t t0_realtime_ns = 0;
  // PlantIo::input_clock_delta_min_ns at the end (null in the JSON when none): with actuator_gw's
  // command_clock_delta_min_ns the report's estimate of a rig host's clock offset (docs/rig-guest.md).
  std::optional<int64_t> input_clock_delta_min_ns;
  // The run ended early on PlantIo::stop_requested() (simulated_s is then up to the last tick published).
  bool stopped = false;
  // Stamp of the last tick published (the summary event's stamp); not in the JSON (it is simulated_s).
  uint64_t end_stamp_ns = 0;
  IntegratorStats integrator;
  std::string to_json() const;
};

class PlantLoop final {
 public:
  // The integrator and sensor model are owned by the caller and must outlive the loop.
  PlantLoop(const model::PhModel& model, PlantIntegrator& integrator, SensorModel& sensors, PlantConfig config);
  PlantLoop(const PlantLoop&) = delete;
  PlantLoop& operator=(const PlantLoop&) = delete;

  // Runs the whole scenario from the integrator's current state (time 0). Throws std::invalid_argument for a
  // bad configuration (rates), std::runtime_error if the integrator fails (after a kHealthIntegratorFailed).
  PlantSummary run(PlantIo& io);
  // The text of the process's "started" event: "plant_sim started: model 'M', N states, ...".
  std::string describe() const;

  int frames_per_tick() const { return frames_per_tick_; }
  uint64_t control_period_ns() const { return control_period_ns_; }
  uint64_t sensor_period_ns() const { return control_period_ns_ / frames_per_tick_; }
  uint64_t n_ticks() const { return n_ticks_; }
  // plant_sim: real time without its peers (the start-up wait timed out) starts at once, not on a first input.
  void set_realtime_start(RealtimeStart start) { config_.realtime_start = start; }

 private:
  hil::msg::SensorFrame sample(uint64_t stamp_ns, uint64_t seq);
  hil::msg::PlantTruth truth(uint64_t stamp_ns, uint64_t seq, double lateness_s) const;
  void health(PlantIo& io, uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code, const std::string& text);
  void poll_faults(PlantIo& io, uint64_t now_ns, PlantSummary& summary);
  // Checks one input; true when accepted (then `forces` holds it).
  bool accept(PlantIo& io, const ForceInput& input, uint64_t tick_ns, Eigen::VectorXd& forces, PlantSummary& s);
  // The real-time start handshake (PlantConfig::realtime_start): waits for the controller's answer, re-sending
  // frame 0. Returns the input to apply over tick 0 if the answer was one (nullopt: a command seen beside the
  // force input, first_tick_timeout_s passed (a WARNING) or a stop).
  std::optional<ForceInput> await_first_input(PlantIo& io, const hil::msg::SensorFrame& frame0, PlantSummary& s,
                                              std::chrono::steady_clock::time_point deadline);
  // CAN mode, before frame 0 of the handshake: waits (until the handshake's deadline) until a force input has come,
  // so that the gateway's writer sends to this reader before the controller answers frame 0 (matching is not
  // symmetric: this reader may match the writer before the writer matches it).
  void await_force_path(PlantIo& io, std::chrono::steady_clock::time_point deadline);

  const model::PhModel& model_;
  PlantIntegrator& integrator_;
  SensorModel& sensors_;
  PlantConfig config_;
  int sensor_output_ = -1;
  int frames_per_tick_ = 1;
  uint64_t control_period_ns_ = 0;
  uint64_t n_ticks_ = 0;
};

// Wall-clock pacing on CLOCK_MONOTONIC with absolute sleeps.
class MonotonicPacer final {
 public:
  MonotonicPacer();  // the epoch is now
  // Sleeps until epoch + offset_ns (absolute, TIMER_ABSTIME); returns the lateness in s (>= 0) on waking.
  double sleep_until(uint64_t offset_ns) const;
  double elapsed_s() const;
  // CLOCK_REALTIME (ns) of the epoch, read beside it.
  int64_t epoch_realtime_ns() const { return epoch_realtime_ns_; }

 private:
  int64_t epoch_ns_ = 0;
  int64_t epoch_realtime_ns_ = 0;
};

}  // namespace hil::plant
