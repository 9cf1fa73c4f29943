#include "plant_sim/plant_loop.hpp"

#include "idl/health.hpp"
#include "idl/json.hpp"
#include "idl/sample_checks.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <spdlog/spdlog.h>

namespace hil::plant {

namespace {
constexpr double kNsPerS = 1e9;
constexpr const char* kSource = "plant_sim";

int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

double to_s(uint64_t ns) { return static_cast<double>(ns) / kNsPerS; }
}  // namespace

MonotonicPacer::MonotonicPacer() : epoch_ns_(monotonic_ns()) {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  epoch_realtime_ns_ = static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

double MonotonicPacer::sleep_until(uint64_t offset_ns) const {
  const int64_t deadline = epoch_ns_ + static_cast<int64_t>(offset_ns);
  timespec ts{};
  ts.tv_sec = deadline / 1000000000LL;
  ts.tv_nsec = deadline % 1000000000LL;
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
  const int64_t late = monotonic_ns() - deadline;
  return late > 0 ? static_cast<double>(late) / kNsPerS : 0.0;
}

double MonotonicPacer::elapsed_s() const { return static_cast<double>(monotonic_ns() - epoch_ns_) / kNsPerS; }

std::string PlantSummary::to_json() const {
  // Every number as it is: nlohmann prints a double as the shortest text that reads back to the same value
  // (was std::ostream at 17 digits: the same doubles, fewer digits where 17 were not needed).
  hil::Json j;
  j["ticks"] = ticks;
  j["frames"] = frames;
  j["frames_resent"] = frames_resent;
  j["forces_accepted"] = forces_accepted;
  j["forces_rejected"] = forces_rejected;
  j["inputs_ignored"] = inputs_ignored;
  j["forces_within_tick"] = forces_within_tick;
  j["lockstep_timeouts"] = lockstep_timeouts;
  j["commands_expired"] = commands_expired;
  j["faults_applied"] = faults_applied;
  j["faults_rejected"] = faults_rejected;
  j["max_lateness_s"] = max_lateness_s;
  j["mean_lateness_s"] = mean_lateness_s;
  j["simulated_s"] = simulated_s;
  j["wall_s"] = wall_s;
  j["real_time_factor"] = real_time_factor;
  j["initial_J"] = initial_J;
  j["final_J"] = final_J;
  j["supplied_J"] = supplied_J;
  j["dissipated_J"] = dissipated_J;
  j["external_J"] = external_J;
  j["energy_residual_J"] = energy_residual_J;
  j["t0_realtime_ns"] = t0_realtime_ns;
  if (input_clock_delta_min_ns) j["input_clock_delta_min_ns"] = *input_clock_delta_min_ns;
  else j["input_clock_delta_min_ns"] = nullptr;
  j["stopped"] = stopped;
  j["integrator_steps"] = integrator.steps;
  j["integrator_rhs"] = integrator.rhs_evaluations;
  j["integrator_setups"] = integrator.linear_solver_setups;
  j["integrator_restarts"] = integrator.restarts;
  return hil::json::dump(j);
}

PlantLoop::PlantLoop(const model::PhModel& model, PlantIntegrator& integrator, SensorModel& sensors,
                     PlantConfig config)
    : model_(model), integrator_(integrator), sensors_(sensors), config_(config) {
  if (!(config_.control_rate_hz > 0) || !(config_.sensor_rate_hz > 0) || !(config_.duration_s >= 0))
    throw std::invalid_argument("plant_sim: rates must be positive and the duration non-negative");
  const double ratio = config_.sensor_rate_hz / config_.control_rate_hz;
  frames_per_tick_ = static_cast<int>(std::lround(ratio));
  if (frames_per_tick_ < 1 || std::abs(ratio - frames_per_tick_) > 1e-9 * ratio)
    throw std::invalid_argument("plant_sim: the sensor rate must be an integer multiple of the control rate (got " +
                                std::to_string(config_.sensor_rate_hz) + " Hz and " +
                                std::to_string(config_.control_rate_hz) + " Hz)");
  control_period_ns_ = static_cast<uint64_t>(std::llround(kNsPerS / config_.control_rate_hz));
  if (control_period_ns_ % frames_per_tick_ != 0)
    throw std::invalid_argument("plant_sim: the sensor period must be a whole number of nanoseconds");
  n_ticks_ = static_cast<uint64_t>(std::llround(config_.duration_s * config_.control_rate_hz));
  if (model_.n_sensors() != sensors_.n_sensors())
    throw std::invalid_argument("plant_sim: the sensor model and the model's C disagree on the number of sensors");
  if (model_.n_sensors() > 0) sensor_output_ = integrator_.prepare_output(model_.C);
}

hil::msg::SensorFrame PlantLoop::sample(uint64_t stamp_ns, uint64_t seq) {
  hil::msg::SensorFrame frame;
  frame.stamp_ns(stamp_ns);
  frame.seq(seq);
  if (sensor_output_ >= 0) {
    std::vector<double> values;
    std::vector<bool> valid;
    sensors_.sample(to_s(stamp_ns), integrator_.output(sensor_output_), values, valid);
    frame.values(std::move(values));
    frame.valid(std::move(valid));
  }
  return frame;
}

hil::msg::PlantTruth PlantLoop::truth(uint64_t stamp_ns, uint64_t seq, double lateness_s) const {
  hil::msg::PlantTruth t;
  t.stamp_ns(stamp_ns);
  t.seq(seq);
  const Eigen::VectorXd x = integrator_.state();
  t.x(std::vector<double>(x.data(), x.data() + x.size()));
  t.hamiltonian_J(integrator_.hamiltonian_J());
  t.supplied_J(integrator_.supplied_J());
  t.dissipated_J(integrator_.dissipated_J());
  t.external_J(integrator_.external_J());
  t.lateness_s(lateness_s);
  return t;
}

void PlantLoop::health(PlantIo& io, uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code,
                       const std::string& text) {
  io.publish_health(hil::dds::health_event(stamp_ns, kSource, severity, code, text));
}

void PlantLoop::poll_faults(PlantIo& io, uint64_t now_ns, PlantSummary& s) {
  hil::msg::FaultCommand cmd;
  while (io.next_fault(cmd)) {
    bool applied = false;
    const auto error = sensors_.apply(cmd, to_s(now_ns), &applied);
    if (error) {
      ++s.faults_rejected;
      health(io, now_ns, hil::msg::SEVERITY_WARNING, kHealthFaultRejected, "fault rejected: " + *error);
    } else if (applied) {
      ++s.faults_applied;
      std::ostringstream os;
      const double begin_s = std::max(to_s(now_ns), to_s(cmd.stamp_ns()));
      const bool later = begin_s > to_s(now_ns);
      os << (later ? "fault scheduled" : "fault applied") << " at t = " << to_s(now_ns) << " s: " << cmd.kind()
         << " on " << cmd.target();
      if (later) os << " from t = " << begin_s << " s";
      if (cmd.kind() != "clear")
        os << " for " << (cmd.duration_s() > 0 ? std::to_string(cmd.duration_s()) + " s" : "ever");
      health(io, now_ns, hil::msg::SEVERITY_INFO, kHealthFaultApplied, os.str());
    }
  }
}

bool PlantLoop::accept(PlantIo& io, const ForceInput& input, uint64_t tick_ns, Eigen::VectorXd& forces,
                       PlantSummary& s) {
  auto error = check_forces(input.force_N, model_.u_max, config_.limit_tolerance);
  if (!error && hil::dds::command_expired(input.valid_until_ns, tick_ns))
    error = "expired: valid_until " + std::to_string(to_s(input.valid_until_ns)) + " s is before the tick";
  if (error) {
    ++s.forces_rejected;
    std::ostringstream os;
    os << "force input (stamp " << to_s(input.stamp_ns) << " s, seq " << input.seq << ") rejected at tick t = "
       << to_s(tick_ns) << " s: " << *error << "; previous forces kept";
    health(io, tick_ns, hil::msg::SEVERITY_ERROR, kHealthForceRejected, os.str());
    return false;
  }
  ++s.forces_accepted;
  forces = Eigen::Map<const Eigen::VectorXd>(input.force_N.data(), static_cast<int>(input.force_N.size()));
  return true;
}

std::string PlantLoop::describe() const {
  std::ostringstream os;
  os << "plant_sim started: model '" << model_.name << "', " << model_.n_state() << " states, "
     << coordinates_name(integrator_.coordinates()) << " coordinates, "
     << (config_.mode == TimeMode::kLockstep ? "lockstep" : "real time") << ", "
     << (config_.actuators == ActuatorSource::kIdeal ? "ideal actuators (mpc/command)" : "CAN actuators (actuators/state)")
     << ", control " << config_.control_rate_hz << " Hz, sensors " << config_.sensor_rate_hz << " Hz, "
     << config_.duration_s << " s, seed " << config_.seed;
  return os.str();
}

void PlantLoop::await_force_path(PlantIo& io, std::chrono::steady_clock::time_point deadline) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  ForceInput in;
  while (!io.stop_requested() && Clock::now() < deadline) {
    if (io.next_force_input(in, std::min<std::chrono::nanoseconds>(deadline - Clock::now(), std::chrono::milliseconds(100)))) {
      spdlog::info("real time start: the force input is live ({:.1f} ms after the peers matched); frame 0 goes out",
                   std::chrono::duration<double>(Clock::now() - start).count() * 1e3);
      return;  // a state before any command (HOLD): nothing to apply
    }
  }
}

std::optional<ForceInput> PlantLoop::await_first_input(PlantIo& io, const hil::msg::SensorFrame& frame0,
                                                       PlantSummary& s, std::chrono::steady_clock::time_point deadline) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const auto resend = std::chrono::nanoseconds(static_cast<int64_t>(config_.resend_interval_s * kNsPerS));
  auto next_resend = start + resend;
  // Wake at least once a control period to look for a command beside the force input (CAN mode).
  const auto poll = std::chrono::nanoseconds(control_period_ns_);
  uint64_t not_carrying = 0;
  const auto started = [&](const char* what) {
    spdlog::info("real time start: {} {:.1f} ms after frame 0 ({} force input(s) without a command before it); the "
                 "clock starts now",
                 what, std::chrono::duration<double>(Clock::now() - start).count() * 1e3, not_carrying);
  };
  // CAN mode: once the controller's command has been seen and the force input is live (a state has come: its
  // writer sends to this reader), the cylinders get kStartGracePeriods to carry the command (a state with a
  // cylinder ACTIVE); after that the clock starts anyway (the first command may have been lost on its way to
  // the gateway, and no other comes while the plant waits).
  const auto grace = kStartGracePeriods * std::chrono::nanoseconds(control_period_ns_);
  std::optional<Clock::time_point> ready_at;
  bool any_input = false;
  while (!io.stop_requested()) {
    const auto now = Clock::now();
    if (!ready_at && any_input && io.command_seen()) ready_at = now;
    if (ready_at && now - *ready_at >= grace) {
      started("the controller's first command came, the force input is live, no cylinder carried it yet");
      return std::nullopt;
    }
    if (now >= deadline) break;
    ForceInput in;
    auto until = std::min({deadline, next_resend, now + poll});
    if (ready_at) until = std::min(until, *ready_at + grace);
    if (io.next_force_input(in, until - now)) {
      any_input = true;
      if (in.carries_command) {
        started("the first force input carrying a command came");
        return in;
      }
      ++not_carrying;  // a gateway's state before its first command: expected, nothing to apply
    } else if (Clock::now() >= next_resend) {
      io.publish_sensors(frame0);  // same seq and content: idempotent for the reader
      ++s.frames_resent;
      next_resend += resend;
    }
  }
  if (!io.stop_requested() && config_.first_tick_timeout_s > 0) {
    std::ostringstream os;
    os << "real time start-up: no force input carrying a command within " << config_.first_tick_timeout_s
       << " s of frame 0 (" << not_carrying << " without one); the real-time clock starts without it";
    health(io, 0, hil::msg::SEVERITY_WARNING, kHealthStartupTimeout, os.str());
  }
  return std::nullopt;
}

PlantSummary PlantLoop::run(PlantIo& io) {
  PlantSummary s;
  s.initial_J = integrator_.hamiltonian_J();
  const bool lockstep = config_.mode == TimeMode::kLockstep;
  const uint64_t frame_ns = sensor_period_ns();
  const auto timeout = std::chrono::nanoseconds(static_cast<int64_t>(config_.lockstep_timeout_s * kNsPerS));
  const auto resend = std::chrono::nanoseconds(static_cast<int64_t>(config_.resend_interval_s * kNsPerS));
  const uint64_t progress_ticks =
      config_.progress_every_s > 0 ? std::max<uint64_t>(1, std::llround(config_.progress_every_s * config_.control_rate_hz)) : 0;

  hil::msg::SensorFrame pending = sample(0, 0);
  auto publish_tick = [&](uint64_t k, uint64_t tick_ns, double lateness_s) {
    poll_faults(io, tick_ns, s);
    io.publish_sensors(pending);
    ++s.frames;
    io.publish_truth(truth(tick_ns, k, lateness_s));
    s.ticks = k + 1;
  };
  // Real time with the start handshake: tick 0 goes out and the clock starts on its first answer.
  std::optional<ForceInput> first_input;
  const bool handshake = !lockstep && config_.realtime_start == RealtimeStart::kFirstInput;
  if (handshake) {
    // One start-up timeout for both waits.
    const auto deadline = std::chrono::steady_clock::now() +
                          std::chrono::nanoseconds(static_cast<int64_t>(config_.first_tick_timeout_s * kNsPerS));
    if (config_.actuators == ActuatorSource::kCan) await_force_path(io, deadline);
    publish_tick(0, 0, 0.0);
    first_input = await_first_input(io, pending, s, deadline);
  }

  MonotonicPacer pacer;
  if (!lockstep) s.t0_realtime_ns = pacer.epoch_realtime_ns();
  Eigen::VectorXd forces = Eigen::VectorXd::Zero(model_.n_inputs());
  // The command in effect: its stamp and valid_until (0 = no expiry), and whether it has expired.
  uint64_t in_effect_stamp_ns = 0, in_effect_until_ns = 0;
  bool expired = false;
  uint64_t expired_at_ns = 0;
  auto accept_input = [&](const ForceInput& in, uint64_t tick_ns) {
    if (!accept(io, in, tick_ns, forces, s)) return false;
    in_effect_stamp_ns = in.stamp_ns;
    in_effect_until_ns = in.valid_until_ns;
    if (expired) {
      expired = false;
      std::ostringstream os;
      os << "fresh command (stamp " << to_s(in.stamp_ns) << " s) at tick t = " << to_s(tick_ns) << " s, "
         << (to_s(tick_ns) - to_s(expired_at_ns)) * 1e3 << " ms after the expiry: its forces are applied";
      health(io, tick_ns, hil::msg::SEVERITY_INFO, kHealthCommandResumed, os.str());
    }
    return true;
  };
  // Real time: the newest input received so far (`newest`, if `have` already holds one that came before).
  auto drain_newest = [&](ForceInput& newest, bool& have) {
    ForceInput input;
    while (io.next_force_input(input, std::chrono::nanoseconds(0))) {
      if (!have || input.stamp_ns >= newest.stamp_ns) {
        if (have) ++s.inputs_ignored;  // superseded by a newer one before it could be applied
        newest = input;
        have = true;
      } else {
        ++s.inputs_ignored;
      }
    }
  };
  const bool frame_updates = !lockstep && config_.force_update == ForceUpdate::kFrame;
  double lateness_sum = 0.0;
  uint64_t lateness_count = 0;
  double last_late_warning_s = -1e300;
  auto note_lateness = [&](double late_s, uint64_t stamp_ns) {
    lateness_sum += late_s;
    ++lateness_count;
    s.max_lateness_s = std::max(s.max_lateness_s, late_s);
    if (late_s > config_.late_warning_s && pacer.elapsed_s() - last_late_warning_s >= 1.0) {
      last_late_warning_s = pacer.elapsed_s();
      std::ostringstream os;
      os << "late by " << late_s * 1e3 << " ms at t = " << to_s(stamp_ns) << " s";
      health(io, stamp_ns, hil::msg::SEVERITY_WARNING, kHealthLate, os.str());
    }
  };

  try {
    for (uint64_t k = 0;; ++k) {
      const uint64_t tick_ns = k * control_period_ns_;
      if (!(handshake && k == 0)) {  // the handshake published tick 0 before the clock started
        double lateness_s = 0.0;
        if (!lockstep) {
          lateness_s = pacer.sleep_until(tick_ns);
          note_lateness(lateness_s, tick_ns);
        }
        publish_tick(k, tick_ns, lateness_s);
      }
      if (progress_ticks && k > 0 && k % progress_ticks == 0)
        spdlog::info("t = {:.3f} s of {:.3f} s, H = {:.6g} J, supplied {:.6g} J, dissipated {:.6g} J, wall {:.2f} s",
                     to_s(tick_ns), config_.duration_s, integrator_.hamiltonian_J(), integrator_.supplied_J(),
                     integrator_.dissipated_J(), pacer.elapsed_s());
      if (k >= n_ticks_) break;
      if (io.stop_requested()) {
        s.stopped = true;
        break;
      }

      // Forces for [t_k, t_{k+1}).
      ForceInput input;
      if (lockstep) {
        bool answered = false;
        const auto tick_timeout =
            k == 0 ? std::max(timeout, std::chrono::nanoseconds(static_cast<int64_t>(config_.first_tick_timeout_s * kNsPerS)))
                   : timeout;
        const auto deadline = std::chrono::steady_clock::now() + tick_timeout;
        auto next_resend = std::chrono::steady_clock::now() + resend;
        while (!answered) {
          if (io.stop_requested()) {
            s.stopped = true;
            break;
          }
          const auto now = std::chrono::steady_clock::now();
          if (now >= deadline) break;
          const auto wait = std::min(deadline, next_resend) - now;
          if (io.next_force_input(input, std::chrono::duration_cast<std::chrono::nanoseconds>(wait))) {
            if (input.stamp_ns != tick_ns) { ++s.inputs_ignored; continue; }
            accept_input(input, tick_ns);
            answered = true;
          } else if (std::chrono::steady_clock::now() >= next_resend) {
            io.publish_sensors(pending);  // same seq and content: idempotent for the reader
            ++s.frames_resent;
            next_resend += resend;
          }
        }
        if (s.stopped) break;  // the run ends at tick k: its forces are not needed
        if (!answered) {
          ++s.lockstep_timeouts;
          std::ostringstream os;
          os << "no force input for tick " << k << " (t = " << to_s(tick_ns) << " s) within "
             << std::chrono::duration<double>(tick_timeout).count() << " s; previous forces held";
          health(io, tick_ns, hil::msg::SEVERITY_WARNING, kHealthLockstepTimeout, os.str());
        }
      } else {
        // Real time: the newest input received so far that passes the check (at tick 0 after the handshake,
        // its answer unless a newer one came).
        bool have = k == 0 && first_input.has_value();
        ForceInput newest = have ? std::move(*first_input) : ForceInput{};
        drain_newest(newest, have);
        if (have) accept_input(newest, tick_ns);
      }
      if (!expired && hil::dds::command_expired(in_effect_until_ns, tick_ns)) {
        expired = true;
        expired_at_ns = tick_ns;
        ++s.commands_expired;
        forces.setZero();
        std::ostringstream os;
        os << "command expired: the one in effect (stamp " << to_s(in_effect_stamp_ns) << " s) was valid until "
           << to_s(in_effect_until_ns) << " s, no newer valid command by tick t = " << to_s(tick_ns)
           << " s; forces set to zero until a fresh command arrives";
        health(io, tick_ns, hil::msg::SEVERITY_ERROR, kHealthCommandExpired, os.str());
      }
      integrator_.set_forces(forces);
      integrator_.hold_forces_until(to_s(tick_ns + control_period_ns_));  // held over the whole tick

      for (int j = 1; j <= frames_per_tick_; ++j) {
        const uint64_t t_ns = tick_ns + static_cast<uint64_t>(j) * frame_ns;
        integrator_.advance_to(to_s(t_ns));
        hil::msg::SensorFrame frame = sample(t_ns, k * frames_per_tick_ + j);
        if (j < frames_per_tick_) {
          if (!lockstep) note_lateness(pacer.sleep_until(t_ns), t_ns);
          io.publish_sensors(frame);
          ++s.frames;
          // --force-update frame: what the cylinders measured acts from the frame after it arrived.
          if (frame_updates) {
            ForceInput newest;
            bool have = false;
            drain_newest(newest, have);
            if (have && accept_input(newest, t_ns)) {
              integrator_.set_forces(forces);
              integrator_.hold_forces_until(to_s(tick_ns + control_period_ns_));
              ++s.forces_within_tick;
            }
          }
        } else {
          pending = std::move(frame);
        }
      }
    }
  } catch (const std::runtime_error& e) {
    health(io, 0, hil::msg::SEVERITY_FATAL, kHealthIntegratorFailed, e.what());
    throw;
  }

  s.input_clock_delta_min_ns = io.input_clock_delta_min_ns();
  s.wall_s = pacer.elapsed_s();
  s.end_stamp_ns = (s.ticks - 1) * control_period_ns_;  // n_ticks_ periods unless stopped
  s.simulated_s = to_s(s.end_stamp_ns);
  s.real_time_factor = s.wall_s > 0 ? s.simulated_s / s.wall_s : 0.0;
  s.mean_lateness_s = lateness_count ? lateness_sum / static_cast<double>(lateness_count) : 0.0;
  s.final_J = integrator_.hamiltonian_J();
  s.supplied_J = integrator_.supplied_J();
  s.dissipated_J = integrator_.dissipated_J();
  s.external_J = integrator_.external_J();
  s.energy_residual_J = integrator_.energy_residual_J();
  s.integrator = integrator_.stats();
  return s;
}

}  // namespace hil::plant
