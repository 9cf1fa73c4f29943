#include "estimator/estimator_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "idl/actuator_status.hpp"
#include "idl/health.hpp"
#include "idl/json.hpp"
#include "idl/sample_checks.hpp"

namespace hil::estimator {

namespace {
constexpr const char* kSource = "estimator";
double stamp_to_s(uint64_t stamp_ns) { return static_cast<double>(stamp_ns) * 1e-9; }
uint64_t s_to_stamp(double t_s) { return static_cast<uint64_t>(t_s * 1e9 + 0.5); }
}  // namespace

InputSource parse_input_source(const std::string& name) {
  if (name == "auto") return InputSource::kAuto;
  if (name == "actuators") return InputSource::kActuators;
  if (name == "command") return InputSource::kCommand;
  throw std::invalid_argument("input source '" + name + "': expected auto, actuators or command");
}

std::string EstimatorSummary::to_json() const {
  Json j;
  j["estimates"] = estimates;
  j["frames_rejected"] = frames_rejected;
  j["inputs_rejected"] = inputs_rejected;
  j["input_waits_timed_out"] = input_waits_timed_out;
  j["estimates_not_sent_after_join"] = estimates_not_sent_after_join;
  j["outliers"] = outliers;
  j["outliers_while_settling"] = outliers_while_settling;
  j["invalid_readings"] = invalid_readings;
  j["lost_frames"] = lost_frames;
  return json::dump(j);
}

int EstimatorLoop::frames_per_estimate(double sensor_rate_hz, double control_rate_hz) {
  const double ratio = sensor_rate_hz / control_rate_hz;
  const long n = std::isfinite(ratio) ? std::lround(ratio) : 0;
  if (!(control_rate_hz > 0.0) || n < 1 || std::abs(static_cast<double>(n) * control_rate_hz - sensor_rate_hz) > 1e-6 * sensor_rate_hz)
    throw std::invalid_argument("--sensor-rate-hz must be a whole multiple of --control-rate-hz");
  return static_cast<int>(n);
}

EstimatorLoop::EstimatorLoop(StateEstimator& estimator, EstimatorLoopConfig config)
    : estimator_(estimator), config_(std::move(config)), n_sensors_(estimator.model().n_sensors()),
      n_inputs_(estimator.model().n_inputs()),
      frames_per_estimate_(frames_per_estimate(config_.sensor_rate_hz, config_.control_rate_hz)),
      control_period_ns_(static_cast<uint64_t>(std::llround(1e9 / config_.control_rate_hz))),
      sensor_period_ns_(static_cast<uint64_t>(std::llround(1e9 / config_.sensor_rate_hz))),
      input_wait_(static_cast<int64_t>(config_.input_wait_ms * 1e3)) {
  if (config_.force_max_N.size() != static_cast<size_t>(n_inputs_))
    throw std::invalid_argument("EstimatorLoop: " + std::to_string(config_.force_max_N.size()) +
                                " force limits for a model of " + std::to_string(n_inputs_) + " actuators");
  if (!(config_.input_wait_ms >= 0.0)) throw std::invalid_argument("EstimatorLoop: input_wait_ms must be >= 0");
}

void EstimatorLoop::health(EstimatorIo& io, uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code,
                           const std::string& text) {
  io.publish_health(hil::dds::health_event(stamp_ns, kSource, severity, code, text));
}

// A rejected sample is reported the first time and then every kReportEvery-th time (counts in the summary).
void EstimatorLoop::reject(EstimatorIo& io, uint64_t& count, uint64_t stamp_ns, uint32_t code, const std::string& what) {
  if (count++ % kReportEvery == 0)
    health(io, stamp_ns, hil::msg::SEVERITY_ERROR, code, what + " (" + std::to_string(count) + " so far)");
}

uint64_t EstimatorLoop::input_stamp(uint64_t stamp_ns, bool command) const {
  if (config_.input_timing == InputTiming::kStamp) return stamp_ns;
  // The answer to frame 0 acts over tick 0: a real-time plant_sim starts its clock on it (the start handshake).
  if (command) return stamp_ns == 0 ? 0 : (newest_frame_ns_ / control_period_ns_ + 1) * control_period_ns_;
  return newest_frame_ns_ + sensor_period_ns_;
}

void EstimatorLoop::accept_state(EstimatorIo& io, const hil::msg::ActuatorState& state) {
  if (auto why = hil::dds::check_actuator_state(state, static_cast<size_t>(n_inputs_))) {
    reject(io, summary_.inputs_rejected, state.stamp_ns(), kHealthInputRejected, "actuators/state rejected: " + *why);
    return;
  }
  const bool partial = std::any_of(state.status().begin(), state.status().end(),
                                   [](uint8_t st) { return hil::dds::actuator_status_not_carried(st); });
  if (!partial) {  // one gateway of the whole building
    measured_.add(input_stamp(state.stamp_ns(), false), state.force_N());
    return;
  }
  if (!merger_) {
    const double ms = config_.gateway_timeout_ms > 0 ? config_.gateway_timeout_ms
                      : config_.input_wait_ms > 0   ? 0.5 * config_.input_wait_ms
                                                    : 500.0;
    // Counted from their arrival (real time) the gateways' parts merge by cylinder, as plant_sim's in real time.
    merger_.emplace(static_cast<std::size_t>(n_inputs_), static_cast<int64_t>(ms * 1e6),
                    config_.input_timing == InputTiming::kArrival ? hil::dds::PartialStateMerge::By::kCylinder
                                                                  : hil::dds::PartialStateMerge::By::kStamp);
  }
  merger_->add(state, std::chrono::duration_cast<std::chrono::nanoseconds>(io.now().time_since_epoch()).count());
  take_merged(io);
}

// The merged states of several gateways that are ready (complete, or past the gateway timeout) become inputs.
void EstimatorLoop::take_merged(EstimatorIo& io) {
  if (!merger_) return;
  const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(io.now().time_since_epoch()).count();
  for (const auto& m : merger_->ready(now)) measured_.add(input_stamp(m.stamp_ns(), false), m.force_N());
  for (const auto& e : merger_->take_events()) {
    if (e.kind != hil::dds::ActuatorStateMerger::Event::Kind::kConflict) continue;
    reject(io, summary_.inputs_rejected, e.stamp_ns, kHealthInputRejected,
           "actuators/state: " + std::to_string(e.actuators.size()) +
               " cylinder(s) carried by two samples of one stamp with other values (two gateways claim them?); "
               "the first value kept");
  }
}

void EstimatorLoop::accept_command(EstimatorIo& io, const hil::msg::ActuatorCommand& command) {
  // The limit is checked with the plant's tolerance: a command the plant would refuse is not an input.
  if (auto why = hil::dds::check_actuator_command(command, config_.force_max_N, kForceLimitTolerance)) {
    reject(io, summary_.inputs_rejected, command.stamp_ns(), kHealthInputRejected, "mpc/command rejected: " + *why);
    return;
  }
  commanded_.add(input_stamp(command.stamp_ns(), true), command.force_N(), command.valid_until_ns());
  newest_answered_ns_ = std::max(newest_answered_ns_.value_or(0), command.stamp_ns());
}

void EstimatorLoop::drain_inputs(EstimatorIo& io) {
  hil::msg::ActuatorState state;
  while (io.next_actuator_state(state, std::chrono::nanoseconds(0))) accept_state(io, state);
  hil::msg::ActuatorCommand command;
  while (io.next_command(command, std::chrono::nanoseconds(0))) accept_command(io, command);
}

// Joining a running loop in lockstep (the first frame is not frame 0, e.g. after a restart): the mpc's commands
// (transient local) tell which ticks it has answered; wait for their history before the first estimate, so that
// no answered tick is estimated and sent again.
void EstimatorLoop::join_running_loop(EstimatorIo& io, const hil::msg::SensorFrame& frame) {
  const auto t_join = io.now();
  auto last_arrival = t_join;
  bool any = !commanded_.empty();
  hil::msg::ActuatorCommand command;
  while (!io.stop_requested()) {
    const auto now = io.now();
    if (any ? now - last_arrival >= kJoinHistoryQuiet : now - t_join >= kJoinWait) break;
    if (io.next_command(command, std::chrono::milliseconds(5))) {
      accept_command(io, command);
      any = true;
      last_arrival = io.now();
    }
  }
  spdlog::info("estimator: joined a running loop at frame {} (t = {:.3f} s): mpc/command history up to t = {:.3f} s "
               "after {:.0f} ms",
               frame.seq(), stamp_to_s(frame.stamp_ns()), stamp_to_s(newest_answered_ns_.value_or(0)),
               std::chrono::duration<double, std::milli>(io.now() - t_join).count());
}

// Lockstep: the input of the frame's period is the sample stamped at the last control tick before the frame.
// plant_sim publishes the frame only after that sample reached it, so it is on its way here too; waiting for it
// makes the estimate independent of the arrival order of the two topics.
void EstimatorLoop::wait_for_input(EstimatorIo& io, bool use_measured, uint64_t tick_ns) {
  const ForceHistory& forces = use_measured ? measured_ : commanded_;
  const auto deadline = io.now() + input_wait_;
  while ((forces.empty() || forces.latest_stamp_ns() < tick_ns) && !io.stop_requested()) {
    const auto left = deadline - io.now();
    if (left <= decltype(left)::zero()) {
      ++summary_.input_waits_timed_out;
      break;
    }
    const auto slice = std::min<std::chrono::nanoseconds>(left, std::chrono::milliseconds(5));
    if (use_measured) {
      hil::msg::ActuatorState state;
      if (io.next_actuator_state(state, slice)) accept_state(io, state);
      else take_merged(io);  // a partial stamp past the gateway timeout
    } else {
      hil::msg::ActuatorCommand command;
      if (io.next_command(command, slice)) accept_command(io, command);
    }
  }
}

std::string EstimatorLoop::sensor_name(int i) const {
  if (i >= 0 && static_cast<size_t>(i) < config_.sensor_names.size()) return config_.sensor_names[static_cast<size_t>(i)];
  std::string name = "#";
  name += std::to_string(i);
  return name;
}

EstimatorSummary EstimatorLoop::run(EstimatorIo& io) {
  summary_ = {};
  measured_ = {};
  commanded_ = {};
  merger_.reset();
  have_seq_ = published_any_ = degraded_ = any_outlier_report_ = false;
  next_seq_ = first_frame_seq_ = valid_run_ = last_outlier_report_ns_ = 0;

  hil::msg::SensorFrame frame;
  while (!io.stop_requested()) {
    if (auto why = io.model_mismatch()) {
      health(io, 0, hil::msg::SEVERITY_FATAL, kHealthModelMismatch, *why + "; estimator stops");
      summary_.end = EstimatorSummary::End::kModelMismatch;
      return summary_;
    }
    drain_inputs(io);
    if (!io.next_sensor_frame(frame, kPollTimeout)) continue;
    drain_inputs(io);  // arrived while the loop waited for this frame: counted as before it (kArrival)
    newest_frame_ns_ = std::max(newest_frame_ns_, frame.stamp_ns());
    if (auto why = hil::dds::check_sensor_frame(frame, static_cast<size_t>(n_sensors_))) {
      reject(io, summary_.frames_rejected, frame.stamp_ns(), kHealthFrameRejected,
             "plant/sensors frame " + std::to_string(frame.seq()) + " rejected: " + *why);
      continue;
    }
    const bool lockstep_wait = input_wait_.count() > 0 && frame.stamp_ns() > 0;
    if (!have_seq_ && lockstep_wait) join_running_loop(io, frame);
    const bool use_measured = config_.input_source == InputSource::kActuators ||
                              (config_.input_source == InputSource::kAuto && !measured_.empty());
    const uint64_t tick_ns =
        frame.stamp_ns() > 0 ? (frame.stamp_ns() - 1) / control_period_ns_ * control_period_ns_ : 0;
    if (lockstep_wait) wait_for_input(io, use_measured, tick_ns);
    const ForceHistory& forces = use_measured ? measured_ : commanded_;
    if (!handle_frame(io, frame, forces.input_before(frame.stamp_ns(), tick_ns, n_inputs_))) continue;
    if (config_.max_duration_s > 0.0 && stamp_to_s(frame.stamp_ns()) >= config_.max_duration_s) {
      summary_.end = EstimatorSummary::End::kDuration;
      return summary_;
    }
  }
  summary_.end = EstimatorSummary::End::kStopped;
  return summary_;
}

bool EstimatorLoop::handle_frame(EstimatorIo& io, const hil::msg::SensorFrame& frame, const Eigen::VectorXd& u_N) {
  if (!have_seq_) first_frame_seq_ = frame.seq();
  // Lost frames: all-invalid frames keep the time grid.
  if (have_seq_ && frame.seq() > next_seq_) {
    summary_.lost_frames += frame.seq() - next_seq_;
    valid_run_ = 0;
    if (!degraded_) {
      degraded_ = true;
      health(io, frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthSensorsInvalid,
             std::to_string(frame.seq() - next_seq_) + " plant/sensors frames lost before frame " +
                 std::to_string(frame.seq()) + " (t = " + std::to_string(stamp_to_s(frame.stamp_ns())) +
                 " s): predicted over the gap");
    }
    Frame gap;
    gap.y = Eigen::VectorXd::Zero(n_sensors_);
    gap.valid.assign(static_cast<size_t>(n_sensors_), false);
    gap.u_N = u_N;
    for (uint64_t s = next_seq_; s < frame.seq(); ++s) estimator_.add_frame(gap);
  }
  if (have_seq_ && frame.seq() < next_seq_) return false;  // old or duplicate
  Frame f;
  f.u_N = u_N;
  f.y = Eigen::Map<const Eigen::VectorXd>(frame.values().data(), n_sensors_);
  f.valid.assign(static_cast<size_t>(n_sensors_), true);
  int n_invalid = 0, first_invalid = -1;
  for (int i = 0; i < n_sensors_; ++i) {
    const bool ok = (static_cast<size_t>(i) >= frame.valid().size() || frame.valid()[static_cast<size_t>(i)]) &&
                    std::isfinite(f.y(i));
    f.valid[static_cast<size_t>(i)] = ok;
    if (!ok) {
      f.y(i) = 0.0;
      if (n_invalid++ == 0) first_invalid = i;
    }
  }
  update_sensor_health(io, frame, n_invalid, first_invalid);
  estimator_.add_frame(f);
  have_seq_ = true;
  next_seq_ = frame.seq() + 1;
  if (frame.seq() % static_cast<uint64_t>(frames_per_estimate_) != 0) return true;
  return estimate_and_publish(io, frame);
}

void EstimatorLoop::update_sensor_health(EstimatorIo& io, const hil::msg::SensorFrame& frame, int n_invalid,
                                         int first_invalid) {
  summary_.invalid_readings += static_cast<uint64_t>(n_invalid);
  if (n_invalid > 0) {
    valid_run_ = 0;
    if (!degraded_) {
      degraded_ = true;
      health(io, frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthSensorsInvalid,
             std::to_string(n_invalid) + " of " + std::to_string(n_sensors_) + " readings invalid in frame " +
                 std::to_string(frame.seq()) + " (t = " + std::to_string(stamp_to_s(frame.stamp_ns())) +
                 " s; first: " + sensor_name(first_invalid) + "): ignored, the model predicts them");
    }
  } else if (degraded_ && ++valid_run_ >= kRecoveryFrames) {
    degraded_ = false;
    health(io, frame.stamp_ns(), hil::msg::SEVERITY_INFO, kHealthSensorsValid,
           "every reading valid for " + std::to_string(kRecoveryFrames) + " frames (t = " +
               std::to_string(stamp_to_s(frame.stamp_ns())) + " s); " + std::to_string(summary_.invalid_readings) +
               " invalid readings and " + std::to_string(summary_.lost_frames) + " lost frames so far");
  }
}

bool EstimatorLoop::estimate_and_publish(EstimatorIo& io, const hil::msg::SensorFrame& frame) {
  const auto e = estimator_.estimate();
  ++summary_.estimates_made;
  if (e.outliers > 0) {
    summary_.outliers += static_cast<uint64_t>(e.outliers);
    if (summary_.estimates_made <= kSettlingEstimates) {
      summary_.outliers_while_settling += static_cast<uint64_t>(e.outliers);
    } else if (!any_outlier_report_ ||
               frame.stamp_ns() >= last_outlier_report_ns_ + s_to_stamp(kOutlierReportPeriod_s)) {
      any_outlier_report_ = true;
      last_outlier_report_ns_ = frame.stamp_ns();
      health(io, frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthOutliers,
             std::to_string(e.outliers) + " readings down-weighted as outliers in the estimate at t = " +
                 std::to_string(stamp_to_s(frame.stamp_ns())) + " s (worst: " + sensor_name(e.worst_outlier_sensor) +
                 " at " + std::to_string(static_cast<int>(std::lround(e.worst_outlier_sigma))) + " sigma); " +
                 std::to_string(summary_.outliers - summary_.outliers_while_settling) + " since the start-up");
    }
  }
  // Restart: an estimate the mpc has answered already (see published_any_) is not sent again.
  if (!published_any_ && newest_answered_ns_ && *newest_answered_ns_ >= frame.stamp_ns()) {
    ++summary_.estimates_not_sent_after_join;
    return false;
  }
  if (!published_any_ && frame.stamp_ns() > 0) {
    health(io, frame.stamp_ns(), hil::msg::SEVERITY_WARNING, kHealthJoinedRunning,
           "joined a running loop: first estimate at t = " + std::to_string(stamp_to_s(frame.stamp_ns())) +
               " s after " + std::to_string(frame.seq() - first_frame_seq_ + 1) + " frames from frame " +
               std::to_string(first_frame_seq_) + " (" + std::to_string(summary_.estimates_not_sent_after_join) +
               " estimates of ticks the mpc had answered not sent)");
  }
  published_any_ = true;
  hil::msg::StateEstimate msg;
  msg.stamp_ns(frame.stamp_ns());
  // seq = control tick of the stamp: contiguous across a restart of this process, a gap where ticks had no
  // estimate.
  msg.seq(frame.seq() / static_cast<uint64_t>(frames_per_estimate_));
  ++summary_.estimates;
  msg.x(std::vector<double>(e.x_full.data(), e.x_full.data() + e.x_full.size()));
  msg.std_dev(std::vector<double>(e.std_dev.data(), e.std_dev.data() + e.std_dev.size()));
  msg.residual(e.residual);
  msg.solve_us(static_cast<uint32_t>(std::lround(e.solve_us)));
  msg.method(config_.method);
  io.publish_estimate(msg);
  return true;
}

}  // namespace hil::estimator
