#include "mpc/mpc_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include <spdlog/spdlog.h>

#include "idl/actuator_status.hpp"
#include "idl/health.hpp"
#include "idl/json.hpp"
#include "idl/sample_checks.hpp"

namespace hil::mpc {

namespace {
constexpr const char* kSource = "mpc";
constexpr auto kStateWait = std::chrono::milliseconds(20);

double stamp_to_s(uint64_t ns) { return static_cast<double>(ns) * 1e-9; }

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}
double p99(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(std::ceil(0.99 * static_cast<double>(v.size()))) - 1);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(i), v.end());
  return v[i];
}
}  // namespace

std::string MpcSummary::to_json() const {
  Json j;  // the solve times to 6 significant digits, as std::ostream printed them
  j["commands"] = commands;
  j["solve_median_ms"] = json::significant(solve_median_ms, 6);
  j["solve_p99_ms"] = json::significant(solve_p99_ms, 6);
  j["overruns"] = overruns;
  j["bad_states"] = bad_states;
  j["skipped_states"] = skipped_states;
  j["bad_actuator_states"] = bad_actuator_states;
  return json::dump(j);
}

MpcLoop::MpcLoop(const hil::model::PhModel& model, MpcController& controller, MpcLoopConfig config)
    : model_(model), controller_(controller), config_(config) {
  m_ = static_cast<std::size_t>(controller_.n_inputs());
  if (model_.actuators.size() != m_ || controller_.n_state() != model_.n_state())
    throw std::invalid_argument("mpc: the model names " + std::to_string(model_.actuators.size()) +
                                " actuators and has " + std::to_string(model_.n_state()) +
                                " states; the controller has " + std::to_string(m_) + " inputs and " +
                                std::to_string(controller_.n_state()) + " states");
  // As idl/dds.hpp's s_to_stamp (this library does not link the DDS layer).
  period_ns_ = static_cast<uint64_t>(controller_.config().control_period_s * 1e9 + 0.5);
  mode_tag_ = config_.state_from_truth ? " [state from plant/truth: test mode]" : "";
  status_ok_.assign(m_, true);
  reported_faulty_.assign(m_, false);
  state_stopped_.assign(m_, false);
  last_carried_ns_.assign(m_, 0);
  healthy_.assign(m_, true);
  why_out_.assign(m_, std::string());
  measured_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
  last_force_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(m_));
}

MpcSummary MpcLoop::summary() const {
  MpcSummary s;
  s.commands = seq_;
  s.overruns = overruns_;
  s.bad_states = bad_states_;
  s.skipped_states = skipped_states_;
  s.bad_actuator_states = bad_actuator_states_;
  s.solve_median_ms = median(solve_ms_);
  s.solve_p99_ms = p99(solve_ms_);
  s.last_answered_ns = last_answered_.value_or(0);
  s.model_mismatch = mismatch_;
  return s;
}

void MpcLoop::health(MpcIo& io, uint64_t stamp_ns, hil::msg::Severity severity, uint32_t code,
                     const std::string& text, const std::vector<std::string>& actuators) {
  io.publish_health(hil::dds::health_event(stamp_ns, kSource, severity, code, text, actuators));
}

MpcSummary MpcLoop::run(MpcIo& io) {
  while (!io.stop_requested()) {
    const Poll p = poll(io);
    if (p == Poll::kModelMismatch) return summary();
    if (p != Poll::kContinue) break;
  }
  io.flush_commands();
  return summary();
}

void MpcLoop::update_availability(MpcIo& io) {
  bool changed = false;
  hil::msg::ActuatorState as;
  while (io.next_actuator_state(as)) {
    if (auto why = hil::dds::check_actuator_state(as, m_)) {
      if (bad_actuator_states_++ == 0)  // reported once; the count is in the summary
        health(io, as.stamp_ns(), hil::msg::SEVERITY_ERROR, kHealthMpcBadActuatorState,
               "actuators/state sample rejected: " + *why + "; actuator health unchanged");
      continue;
    }
    if (!newest_actuator_state_ns_) last_carried_ns_.assign(m_, as.stamp_ns());  // a cylinder never carried: from here
    newest_actuator_state_ns_ = std::max(newest_actuator_state_ns_.value_or(0), as.stamp_ns());
    for (size_t i = 0; i < m_; ++i) {
      if (hil::dds::actuator_status_not_carried(as.status()[i])) continue;  // another gateway's cylinder
      last_carried_ns_[i] = std::max(last_carried_ns_[i], as.stamp_ns());
      const bool ok = !hil::dds::actuator_status_faulty(as.status()[i]);
      if (!ok && status_ok_[i]) why_out_[i] = "faulty on actuators/state";
      status_ok_[i] = ok;
      measured_(static_cast<Eigen::Index>(i)) = as.force_N()[i];
    }
    for (size_t i = 0; i < m_; ++i) {
      const bool stopped = *newest_actuator_state_ns_ - last_carried_ns_[i] > kStateStoppedPeriods * period_ns_;
      if (stopped && !state_stopped_[i]) {
        why_out_[i] = "without actuators/state since t = " + std::to_string(stamp_to_s(last_carried_ns_[i])) +
                      " s (its gateway stopped?)";
        measured_(static_cast<Eigen::Index>(i)) = 0.0;  // the plant applies 0 N to a cylinder without state
      }
      state_stopped_[i] = stopped;
    }
    // The force after the cylinders applied command as.seq(): the augmented prediction's initial force.
    controller_.set_measured_force(as.seq(), measured_);
    changed = true;
  }
  hil::msg::HealthEvent he;
  while (io.next_actuator_health(he)) {
    if (he.source() == kSource || he.actuators().empty()) continue;
    const bool faulty = he.severity() >= hil::msg::SEVERITY_ERROR;
    if (!faulty && he.severity() != hil::msg::SEVERITY_INFO) continue;  // a warning changes nothing
    for (const auto& name : he.actuators()) {
      const auto it = std::find_if(model_.actuators.begin(), model_.actuators.end(),
                                   [&](const auto& a) { return a.name == name; });
      if (it == model_.actuators.end()) {
        health(io, last_answered_.value_or(0), hil::msg::SEVERITY_WARNING, kHealthMpcUnknownActuator,
               "health event " + std::to_string(he.code()) + " from " + he.source() + " names actuator '" + name +
                   "', which this model does not have; ignored");
        continue;
      }
      const auto i = static_cast<size_t>(it - model_.actuators.begin());
      if (faulty && !reported_faulty_[i])
        why_out_[i] = "reported faulty by " + he.source() + " (health " + std::to_string(he.code()) + ")";
      reported_faulty_[i] = faulty;
      changed = true;
    }
  }
  if (!changed) return;
  std::vector<bool> now(m_);
  for (size_t i = 0; i < m_; ++i) now[i] = status_ok_[i] && !reported_faulty_[i] && !state_stopped_[i];
  for (size_t i = 0; i < m_; ++i) {
    if (now[i] == healthy_[i]) continue;
    const std::string& name = model_.actuators[i].name;
    if (now[i])
      health(io, last_answered_.value_or(0), hil::msg::SEVERITY_INFO, kHealthMpcActuatorRestored,
             "actuator " + name + " back in the problem", {name});
    else
      health(io, last_answered_.value_or(0), hil::msg::SEVERITY_WARNING, kHealthMpcActuatorExcluded,
             "actuator " + name + " " + why_out_[i] + ": out of the problem", {name});
  }
  healthy_ = now;
  controller_.set_actuator_health(healthy_, measured_);
}

bool MpcLoop::take_state(MpcIo& io, std::chrono::milliseconds wait, Queued& out) {
  hil::msg::StateEstimate e;
  if (!io.next_state(e, wait)) return false;
  out.stamp = e.stamp_ns();
  out.bad = hil::dds::check_state_estimate(e, static_cast<size_t>(controller_.n_state()));
  out.x = std::move(e.x());
  return true;
}

MpcLoop::Poll MpcLoop::poll(MpcIo& io) {
  if (mismatch_) return Poll::kModelMismatch;
  if (auto why = io.model_info_mismatch()) {
    mismatch_ = std::move(why);
    return Poll::kModelMismatch;
  }
  update_availability(io);

  Queued first;
  if (!take_state(io, kStateWait, first)) {
    if (config_.idle_exit_s > 0 && last_answered_ &&
        std::chrono::duration<double>(io.now() - last_state_wall_).count() > config_.idle_exit_s)
      return Poll::kIdle;
    return Poll::kContinue;
  }
  // Drain the queue and pick the newest valid sample by stamp (none valid: the last one).
  std::vector<Queued> queue;
  queue.push_back(std::move(first));
  for (Queued q; take_state(io, std::chrono::milliseconds(0), q);) queue.push_back(std::move(q));
  size_t pick = queue.size() - 1;
  for (size_t i = 0; i < queue.size(); ++i)
    if (!queue[i].bad && (queue[pick].bad || queue[i].stamp > queue[pick].stamp)) pick = i;
  for (size_t i = 0; i < queue.size(); ++i) {
    if (i == pick || !queue[i].bad) continue;
    ++bad_states_;
    health(io, queue[i].stamp, hil::msg::SEVERITY_ERROR, kHealthMpcBadState,
           "state sample at t=" + std::to_string(stamp_to_s(queue[i].stamp)) + " s rejected: " + *queue[i].bad +
               "; not answered (a newer state was queued)");
  }
  const uint64_t skipped = queue.size() - 1;
  const uint64_t stamp = queue[pick].stamp;
  skipped_states_ += skipped;
  if (skipped > 0 && (skip_events_++ < 5 || skip_events_ % 100 == 0))
    health(io, stamp, hil::msg::SEVERITY_WARNING, kHealthMpcStatesSkipped,
           std::to_string(skipped) + " other queued state sample(s) skipped: answering t = " +
               std::to_string(stamp_to_s(stamp)) + " s, the newest valid one");
  last_state_wall_ = io.now();
  if (last_answered_ && stamp <= *last_answered_) return Poll::kContinue;  // duplicate or stale

  answer(io, queue[pick]);
  if (config_.duration_s > 0 &&
      stamp_to_s(stamp) + 0.5 * controller_.config().control_period_s >= config_.duration_s)
    return Poll::kDurationReached;
  return Poll::kContinue;
}

void MpcLoop::answer(MpcIo& io, const Queued& state) {
  const uint64_t stamp = state.stamp;
  Eigen::VectorXd force;
  Eigen::MatrixXd plan;  // m x rows, period-major on the wire; none with a repeated command
  hil::msg::MpcDiagnostics diag;
  if (state.bad) {
    ++bad_states_;
    health(io, stamp, hil::msg::SEVERITY_ERROR, kHealthMpcBadState,
           "state sample at t=" + std::to_string(stamp_to_s(stamp)) + " s rejected: " + *state.bad +
               "; previous command repeated");
    force = last_force_;
    controller_.record_command(force);  // it is a command too (the augmented prediction counts it)
    diag.status(2);
  } else {
    const Eigen::VectorXd x =
        Eigen::Map<const Eigen::VectorXd>(state.x.data(), static_cast<Eigen::Index>(state.x.size()));
    const MpcStep step = controller_.step(x, stamp);  // the stamp: the load observer's pairs
    force = step.force_N;
    plan = step.plan_N;
    solve_ms_.push_back(step.solution.solve_s * 1e3);
    diag.solve_us(static_cast<uint32_t>(step.solution.solve_s * 1e6));
    diag.iterations(static_cast<uint32_t>(step.solution.iterations));
    diag.cost(step.solution.objective);
    diag.active_set_size(static_cast<uint32_t>(step.solution.active_bounds));
    diag.status(step.solution.converged ? 0 : 1);
    diag.overrun(step.overrun);
    if (step.overrun) {
      ++overruns_;
      if (overruns_ <= 5 || overruns_ % 100 == 0)
        health(io, stamp, hil::msg::SEVERITY_WARNING, kHealthMpcOverrun,
               "solve took " + std::to_string(step.solution.solve_s * 1e3) + " ms > budget " +
                   std::to_string(controller_.config().solve_budget_s * 1e3) + " ms (" + std::to_string(overruns_) +
                   " overruns)");
    }
    if (step.used_shifted_plan)
      health(io, stamp, hil::msg::SEVERITY_WARNING, kHealthMpcShiftedPlan,
             "solver result not finite: shifted plan sent");
  }
  last_force_ = force;
  hil::msg::ActuatorCommand cmd;
  cmd.stamp_ns(stamp);
  cmd.seq(seq_);
  cmd.force_N(std::vector<double>(force.data(), force.data() + force.size()));
  cmd.valid_until_ns(stamp + 2 * period_ns_);
  if (plan.size() > 0) {  // column-major m x rows: row j's forces are contiguous
    cmd.plan_force_N(std::vector<double>(plan.data(), plan.data() + plan.size()));
    cmd.plan_step_ns(period_ns_);
  }
  io.publish_command(cmd);
  diag.stamp_ns(stamp);
  diag.seq(seq_);
  io.publish_diagnostics(diag);
  ++seq_;
  // A rejected sample is answered (the plant may wait for this tick) but does not count as answered.
  if (!state.bad) last_answered_ = stamp;
  if (seq_ % 100 == 0)
    spdlog::info("mpc: t = {:.3f} s, {} commands, solve median {:.2f} ms{}", stamp_to_s(stamp), seq_,
                 median(solve_ms_), mode_tag_);
}

}  // namespace hil::mpc
