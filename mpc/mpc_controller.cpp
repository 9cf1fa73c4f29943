#include "mpc/mpc_controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "model/reduction.hpp"

namespace hil::mpc {

namespace {
// Commands kept for the augmented prediction beyond the delay (late measurements still find theirs).
constexpr size_t kHistorySpare = 16;

// The state weight of the full model in the reduced coordinates x_r = (p_r, q_r) = (eta', eta) (M_r = I):
// p = M Phi p_r and q = Phi q_r, so x^T W x = p_r^T (Phi^T M Wp M Phi) p_r + q_r^T (Phi^T Wq Phi) q_r. W = Q maps
// to Q_r exactly (H_r(x_r) = H(V x_r)); a DOF subset S gives Wp_r = Phi_S^T M_SS Phi_S, Wq_r = Phi_S^T K_SS Phi_S.
StateWeight reduced_weight(const StateWeight& w, const hil::model::PhModel& full, const Eigen::MatrixXd& Phi) {
  switch (w.kind) {
    case StateWeight::Kind::kZero:
    case StateWeight::Kind::kHamiltonian:
      return w;
    case StateWeight::Kind::kDofSubset: {
      const int n = full.n_dof(), s = static_cast<int>(w.dofs.size());
      if (s == 0) throw std::invalid_argument("mpc: the DOF-subset weight has no DOFs");
      Eigen::MatrixXd Mss(s, s), Kss(s, s), Phi_s(s, Phi.cols());
      for (int i = 0; i < s; ++i) {
        if (w.dofs[i] < 0 || w.dofs[i] >= n)
          throw std::invalid_argument("mpc: weighted DOF " + std::to_string(w.dofs[i]) + " is out of range 0.." +
                                      std::to_string(n - 1));
        Phi_s.row(i) = Phi.row(w.dofs[i]);
        for (int j = 0; j < s; ++j) Mss(i, j) = full.M(w.dofs[i], w.dofs[j]), Kss(i, j) = full.K(w.dofs[i], w.dofs[j]);
      }
      return StateWeight::state_blocks(Phi_s.transpose() * Mss * Phi_s, Phi_s.transpose() * Kss * Phi_s);
    }
    case StateWeight::Kind::kStateBlocks: {
      const int n = full.n_dof();
      if (w.Wp.rows() != n || w.Wp.cols() != n || w.Wq.rows() != n || w.Wq.cols() != n)
        throw std::invalid_argument("mpc: the state-block weight needs Wp and Wq of size " + std::to_string(n) + " x " +
                                    std::to_string(n));
      const Eigen::MatrixXd MPhi = full.M * Phi;
      return StateWeight::state_blocks(MPhi.transpose() * w.Wp * MPhi, Phi.transpose() * w.Wq * Phi);
    }
  }
  return w;
}
}  // namespace

MpcController::MpcController(const hil::model::PhModel& model, const MpcConfig& config)
    : model_(model), config_(config), u_max_(model.u_max) {
  if (!(config.control_period_s > 0)) throw std::invalid_argument("mpc: control period must be > 0 s");
  if (config.horizon_steps < 1) throw std::invalid_argument("mpc: horizon must be at least one step");
  healthy_.assign(static_cast<size_t>(n_inputs()), true);
  measured_force_N_ = Eigen::VectorXd::Zero(n_inputs());
  OcpSpec spec;
  spec.h_s = config_.control_period_s;
  spec.n_steps = config_.horizon_steps;
  spec.weight = config_.weight;
  if (config.prediction_modes < 0)
    throw std::invalid_argument("mpc: prediction_modes must be >= 0 (0: the full model), got " +
                                std::to_string(config.prediction_modes));
  if (config.prediction_modes > 0) {
    hil::model::ReductionOptions ro;
    ro.n_modes = std::min(config.prediction_modes, model.n_dof());
    ro.static_correction = config.prediction_static_correction;
    hil::model::ReducedModel red = hil::model::reduce_modal(model, ro);
    spec.weight = reduced_weight(config_.weight, model, red.Phi);
    lift_ = std::move(red.V);
    projection_ = red.W.transpose();
    prediction_ = std::move(red.model);
    prediction_eigenmodes_ = red.n_modes;
    prediction_static_shapes_ = red.n_static;
    reduced_ = true;
  }
  if (config.explicit_max_variables < 0) throw std::invalid_argument("mpc: explicit_max_variables must be >= 0");
  spec.explicit_max_variables = config.explicit_max_variables;
  spec.cost = config_.cost;
  spec.mu = config_.mu;
  spec.actuator_time_constants_s = config_.actuator_time_constants_s;
  spec.supply_form = config_.supply_form;
  spec.input_rate_weight_J = config_.input_rate_weight_J;
  spec.input_acceleration_weight_J = config_.input_acceleration_weight_J;
  spec.load_prediction = config_.load_prediction;
  spec.load_reference = config_.load_reference;
  const double tau_l = config_.load_filter_time_constant_s;
  if (!(tau_l >= 0.0) || !std::isfinite(tau_l))
    throw std::invalid_argument("mpc: the load filter's time constant must be finite and >= 0 s");
  load_b_ = tau_l > 0.0 ? std::exp(-config_.control_period_s / tau_l) : 0.0;
  const double tau_f = config_.input_filter_time_constant_s;
  if (!(tau_f >= 0.0) || !std::isfinite(tau_f))
    throw std::invalid_argument("mpc: the input filter's time constant must be finite and >= 0 s");
  filter_b_ = tau_f > 0.0 ? std::exp(-config_.control_period_s / tau_f) : 0.0;
  filter_predicted_ = tau_f > 0.0 && config_.input_filter_in_prediction;
  if (filter_predicted_) {
    bool lag = false;
    for (double t : config_.actuator_time_constants_s) lag |= t > 0.0;
    if (lag || config.command_delay_periods > 0)
      throw std::invalid_argument("mpc: the input filter in the prediction needs ideal actuators and no command delay");
    spec.actuator_time_constants_s.assign(static_cast<size_t>(n_inputs()), tau_f);
  }
  previous_plan_N_ = Eigen::VectorXd::Zero(n_inputs());
  filter_state_N_ = Eigen::VectorXd::Zero(n_inputs());
  if (config.plan_rows < 0 || config.plan_rows >= config.horizon_steps)
    throw std::invalid_argument("mpc: planned inputs per command must be 0.." +
                                std::to_string(config.horizon_steps - 1) + ", below the horizon of " +
                                std::to_string(config.horizon_steps) + " steps (got " +
                                std::to_string(config.plan_rows) + ")");
  if (config.command_delay_periods < 0 || config.command_delay_periods > kMaxCommandDelayPeriods)
    throw std::invalid_argument("mpc: the command delay must be 0.." + std::to_string(kMaxCommandDelayPeriods) +
                                " periods (got " + std::to_string(config.command_delay_periods) + ")");
  ocp_ = std::make_unique<ModalOcp>(prediction_model(), spec);  // prepared now, not in the first period
  augmented_ = ocp_->has_actuator_lag() || config.command_delay_periods > 0;
  lag_a_ = ocp_->lag_factors().array();
  plan_v_ = Eigen::MatrixXd::Zero(n_inputs(), config.horizon_steps);
  if (filter_predicted_) augmented_ = false;  // the filter's own recursion (step()), not the cylinders' history
  if (config_.load_prediction) load_N_ = Eigen::VectorXd::Zero(prediction_model().n_dof());
}

void MpcController::observe_load(const Eigen::VectorXd& x_pred, std::optional<uint64_t> stamp_ns) {
  // The pair (previous state, this state) is one period apart when no other command went out between them
  // (a rejected state's repeated command) and, with stamps, they are one period apart.
  bool adjacent = load_have_prev_ && commands_sent_ == load_prev_commands_ + 1;
  if (adjacent && stamp_ns && load_prev_stamp_) {
    const double period_ns = config_.control_period_s * 1e9;
    const double dt = static_cast<double>(*stamp_ns) - static_cast<double>(*load_prev_stamp_);
    adjacent = std::abs(dt - period_ns) <= 0.5 * period_ns;
  }
  if (adjacent) {
    // The force that acted over the period: the last command sent (the filter's output when there is one), or
    // with a lag or delay the augmented prediction's F(k-1-d).
    const int64_t k = static_cast<int64_t>(commands_sent_);
    const Eigen::VectorXd acting = augmented_ ? force_after(k - 1 - config_.command_delay_periods) : filter_state_N_;
    const Eigen::VectorXd raw = ocp_->load_residual(load_prev_x_, acting, x_pred);
    if (raw.allFinite()) {
      load_N_ = load_updates_ == 0 ? raw : Eigen::VectorXd(load_b_ * load_N_ + (1.0 - load_b_) * raw);
      ++load_updates_;
    }
  }
  load_prev_x_ = x_pred;
  load_prev_stamp_ = stamp_ns;
  load_prev_commands_ = commands_sent_;
  load_have_prev_ = true;
}

void MpcController::set_actuator_health(const std::vector<bool>& healthy, const Eigen::VectorXd& measured_force_N) {
  if (healthy.size() != static_cast<size_t>(n_inputs()) || measured_force_N.size() != n_inputs())
    throw std::invalid_argument("mpc: actuator health of wrong length");
  healthy_ = healthy;
  measured_force_N_ = measured_force_N;
}

void MpcController::set_measured_force(uint64_t seq, const Eigen::VectorXd& force_N) {
  if (force_N.size() != n_inputs()) throw std::invalid_argument("mpc: measured force of wrong length");
  if (!augmented_ || seq >= commands_sent_ || !force_N.allFinite()) return;
  const uint64_t first = commands_sent_ - history_.size();
  if (seq < first) return;
  const size_t j = static_cast<size_t>(seq - first);
  for (size_t i = j + 1; i < history_.size(); ++i)
    if (history_[i].measured) return;  // a newer measurement is in already
  history_[j].force_after_N = force_N.cwiseMax(-u_max_).cwiseMin(u_max_);
  history_[j].measured = true;
  for (size_t i = j + 1; i < history_.size(); ++i)  // propagate with the commands sent since
    history_[i].force_after_N =
        (lag_a_ * history_[i - 1].force_after_N.array() + (1.0 - lag_a_) * history_[i].command_N.array()).matrix();
}

void MpcController::record_command(const Eigen::VectorXd& force_N) {
  if (force_N.size() != n_inputs()) throw std::invalid_argument("mpc: command of wrong length");
  if (augmented_) note_command(force_N);
  filter_state_N_ = force_N;
  ++commands_sent_;
}

void MpcController::note_command(const Eigen::VectorXd& command_N) {
  Sent s;
  s.command_N = command_N;
  const Eigen::VectorXd before = force_after(static_cast<int64_t>(commands_sent_) - 1);
  s.force_after_N = (lag_a_ * before.array() + (1.0 - lag_a_) * command_N.array()).matrix();
  history_.push_back(std::move(s));
  while (history_.size() > static_cast<size_t>(config_.command_delay_periods) + kHistorySpare) history_.pop_front();
}

Eigen::VectorXd MpcController::prediction_state(const Eigen::VectorXd& x) const {
  if (x.size() != n_state())
    throw std::invalid_argument("mpc: state of length " + std::to_string(x.size()) + ", expected " +
                                std::to_string(n_state()));
  return reduced_ ? Eigen::VectorXd(projection_ * x) : x;
}

Eigen::MatrixXd MpcController::prediction_basis() const {
  return reduced_ ? lift_ : Eigen::MatrixXd::Identity(n_state(), n_state());
}

Eigen::VectorXd MpcController::force_after(int64_t seq) const {
  const int64_t first = static_cast<int64_t>(commands_sent_) - static_cast<int64_t>(history_.size());
  if (seq < first || seq < 0) return Eigen::VectorXd::Zero(n_inputs());
  return history_[static_cast<size_t>(seq - first)].force_after_N;
}

MpcStep MpcController::step(const Eigen::VectorXd& x, std::optional<uint64_t> stamp_ns) {
  if (x.size() != n_state())
    throw std::invalid_argument("mpc: state of length " + std::to_string(x.size()) + ", expected " +
                                std::to_string(n_state()));
  const ModalOcp& ocp = *ocp_;
  MpcStep out;
  const Eigen::VectorXd x_pred = prediction_state(x);  // W^T x on the reduced prediction model, else x
  if (config_.load_prediction) observe_load(x_pred, stamp_ns);
  const Eigen::VectorXd& load = load_N_;  // empty without the option: the paper's prediction

  // Iteration budget from the median measured cost of one outer iteration.
  OcpSolverOptions opt = config_.solver;
  if (!iteration_s_.empty()) {
    std::vector<double> s(iteration_s_.begin(), iteration_s_.end());
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    const double per_iter = std::max(1e-7, s[s.size() / 2]);
    opt.max_iterations = std::clamp(static_cast<int>(config_.solve_budget_s / per_iter), 1, opt.max_iterations);
  }
  Eigen::MatrixXd start = shift_inputs(plan_v_);
  for (int i = 0; i < n_inputs(); ++i)
    if (!healthy_[static_cast<size_t>(i)]) start.row(i).setZero();
  OcpSolver solver(ocp, opt);
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<bool> fixed(healthy_.size());
  for (size_t i = 0; i < healthy_.size(); ++i) fixed[i] = !healthy_[i];
  Eigen::VectorXd previous;  // the rate term's u_-1 (empty without it: the paper's call)
  if (config_.input_rate_weight_J > 0.0 || config_.input_acceleration_weight_J > 0.0) {
    previous = previous_plan_N_;
    for (int i = 0; i < n_inputs(); ++i)
      if (!healthy_[static_cast<size_t>(i)]) previous(i) = 0.0;
  }
  if (augmented_) {
    // The committed forces F(k-d) .. F(k-1) act first; the OCP starts d periods ahead with force F(k-1).
    const int d = config_.command_delay_periods;
    const int64_t k = static_cast<int64_t>(commands_sent_);
    Eigen::MatrixXd committed(n_inputs(), d);
    for (int j = 0; j < d; ++j) committed.col(j) = force_after(k - d + j);
    const Eigen::VectorXd x_start = ocp.simulate(x_pred, committed, load);
    Eigen::VectorXd f0 = force_after(k - 1);
    for (int i = 0; i < n_inputs(); ++i)
      if (!healthy_[static_cast<size_t>(i)]) f0(i) = 0.0;
    out.solution = solver.solve(x_start, start, fixed, f0, previous, load);
  } else if (filter_predicted_) {
    // The filter acts like a lag from the last command sent.
    Eigen::VectorXd f0 = filter_state_N_;
    for (int i = 0; i < n_inputs(); ++i)
      if (!healthy_[static_cast<size_t>(i)]) f0(i) = 0.0;
    out.solution = solver.solve(x_pred, start, fixed, f0, previous, load);
  } else {
    out.solution = solver.solve(x_pred, start, fixed, {}, previous, load);
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (out.solution.iterations > 0) {
    iteration_s_.push_back(elapsed / out.solution.iterations);
    if (iteration_s_.size() > 50) iteration_s_.pop_front();
  }
  out.overrun = elapsed > config_.solve_budget_s;
  out.budget_exhausted = !out.solution.converged && out.solution.iterations >= opt.max_iterations;

  const bool finite = out.solution.v.allFinite() && out.solution.v.rows() == n_inputs() &&
                      out.solution.v.cols() == config_.horizon_steps;
  if (finite) {
    plan_v_ = out.solution.v;
  } else {
    plan_v_ = start;  // the shifted previous plan
    out.used_shifted_plan = true;
  }
  // The force sent for the plan's column k of input i: its planned force (a faulty actuator's measured one),
  // finite; unclamped (previous_plan_N_ takes it before the filter) and sent (through the command filter from
  // `before`, the force sent the period before, and within the limits).
  const auto planned = [&](int i, int k) {
    double f = healthy_[static_cast<size_t>(i)] ? plan_v_(i, k) * u_max_(i) : measured_force_N_(i);
    return std::isfinite(f) ? f : 0.0;
  };
  const auto sent = [&](int i, double f, double before) {
    if (healthy_[static_cast<size_t>(i)] && filter_b_ > 0.0) f = filter_b_ * before + (1.0 - filter_b_) * f;
    return std::clamp(f, -u_max_(i), u_max_(i));
  };
  out.force_N.resize(n_inputs());
  for (int i = 0; i < n_inputs(); ++i) {
    const bool healthy = healthy_[static_cast<size_t>(i)];
    const double f = planned(i, 0);
    previous_plan_N_(i) = healthy ? std::clamp(f, -u_max_(i), u_max_(i)) : 0.0;
    out.force_N(i) = sent(i, f, filter_state_N_(i));
    if (!healthy) ++out.excluded_actuators;
  }
  filter_state_N_ = out.force_N;
  // The next plan_rows columns, the command filter continued over them.
  out.plan_N.resize(n_inputs(), config_.plan_rows);
  for (int j = 0; j < config_.plan_rows; ++j)
    for (int i = 0; i < n_inputs(); ++i)
      out.plan_N(i, j) = sent(i, planned(i, j + 1), j == 0 ? out.force_N(i) : out.plan_N(i, j - 1));
  if (augmented_) note_command(out.force_N);
  ++commands_sent_;
  return out;
}

}  // namespace hil::mpc
