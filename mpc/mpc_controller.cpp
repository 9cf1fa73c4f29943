#include "mpc/mpc_controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace hil::mpc {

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
  spec.cost = config_.cost;
  spec.mu = config_.mu;
  ocp_ = std::make_unique<ModalOcp>(model_, spec);  // prepared now, not in the first period
  plan_v_ = Eigen::MatrixXd::Zero(n_inputs(), config.horizon_steps);
}

void MpcController::set_actuator_health(const std::vector<bool>& healthy, const Eigen::VectorXd& measured_force_N) {
  if (healthy.size() != static_cast<size_t>(n_inputs()) || measured_force_N.size() != n_inputs())
    throw std::invalid_argument("mpc: actuator health of wrong length");
  healthy_ = healthy;
  measured_force_N_ = measured_force_N;
}

MpcStep MpcController::step(const Eigen::VectorXd& x) {
  if (x.size() != n_state())
    throw std::invalid_argument("mpc: state of length " + std::to_string(x.size()) + ", expected " +
                                std::to_string(n_state()));
  const ModalOcp& ocp = *ocp_;
  MpcStep out;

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
  out.solution = solver.solve(x, start, fixed);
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
  out.force_N.resize(n_inputs());
  for (int i = 0; i < n_inputs(); ++i) {
    double f = healthy_[static_cast<size_t>(i)] ? plan_v_(i, 0) * u_max_(i) : measured_force_N_(i);
    if (!std::isfinite(f)) f = 0.0;
    out.force_N(i) = std::clamp(f, -u_max_(i), u_max_(i));
    if (!healthy_[static_cast<size_t>(i)]) ++out.excluded_actuators;
  }
  return out;
}

}  // namespace hil::mpc
