// Smooth inputs (docs/mpc.md, "Smooth inputs"): each smoothing option does what it says, against direct
// simulations independent of the modal code, its derivatives and the explicit form are exact, and with the
// options off every number is the paper's problem's bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mpc/mpc_controller.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace hil::mpc {
namespace {

using hil::model::PhModel;

OcpSpec base_spec(const test::SyntheticFrame& f, StateWeight w = StateWeight::hamiltonian()) {
  OcpSpec spec;
  spec.h_s = 0.01;
  spec.n_steps = 30;
  spec.weight = w;
  (void)f;
  return spec;
}

Eigen::MatrixXd random_inputs(int m, int N, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  return Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); });
}

// sum_k |v_k - v_k-1|^2 with v_-1 = prev (scaled).
double rate_sum(const Eigen::MatrixXd& v, const Eigen::VectorXd& prev) {
  double s = (v.col(0) - prev).squaredNorm();
  for (Eigen::Index k = 1; k < v.cols(); ++k) s += (v.col(k) - v.col(k - 1)).squaredNorm();
  return s;
}

// Gradient, Hessian products and the prepared diagonal blocks are exact (quadratic identities), and the
// explicit form's offsets (initial force, previous command) give the gradient at zero and the minimiser.
void expect_exact_derivatives(const ModalOcp& ocp, const PhModel& model, const Eigen::VectorXd& f0,
                              const Eigen::VectorXd& prev, std::mt19937& rng) {
  const int m = ocp.n_inputs(), N = ocp.n_steps();
  const Eigen::Index nv = ocp.n_variables();
  const Eigen::MatrixXd v = random_inputs(m, N, rng), s = random_inputs(m, N, rng);
  Eigen::MatrixXd g, g2, Hs;
  const double J = ocp.objective(model.x0, v, &g, f0, prev);
  const double J2 = ocp.objective(model.x0, v + s, &g2, f0, prev);
  ocp.hessian_times(s, &Hs);
  const double scale = std::abs(J) + std::abs(J2) + 1.0;
  EXPECT_NEAR(J2, J + (g.array() * s.array()).sum() + 0.5 * (s.array() * Hs.array()).sum(), 1e-9 * scale);
  EXPECT_LE((g2 - g - Hs).cwiseAbs().maxCoeff(), 1e-9 * (Hs.cwiseAbs().maxCoeff() + g.cwiseAbs().maxCoeff()));
  for (int k : {0, 1, N / 2, N - 2, N - 1})
    for (int j : {0, m - 1}) {
      Eigen::MatrixXd e = Eigen::MatrixXd::Zero(m, N), He;
      e(j, k) = 1.0;
      ocp.hessian_times(e, &He);
      EXPECT_LE((He.col(k) - ocp.hessian_block(k).col(j)).cwiseAbs().maxCoeff(),
                1e-9 * ocp.hessian_block(k).cwiseAbs().maxCoeff())
          << "block of step " << k << ", input " << j;
    }
  ASSERT_TRUE(ocp.has_explicit_form());
  Eigen::VectorXd g0, v_unc;
  ocp.gradient_at_zero(model.x0, &g0, f0, prev);
  ocp.unconstrained_minimiser(model.x0, &v_unc, f0, prev);
  Eigen::MatrixXd gz, gu;
  ocp.objective(model.x0, Eigen::MatrixXd::Zero(m, N), &gz, f0, prev);
  ocp.objective(model.x0, Eigen::Map<const Eigen::MatrixXd>(v_unc.data(), m, N), &gu, f0, prev);
  EXPECT_LE((Eigen::Map<const Eigen::VectorXd>(gz.data(), nv) - g0).cwiseAbs().maxCoeff(), 1e-10 * g0.cwiseAbs().maxCoeff());
  EXPECT_LE(gu.cwiseAbs().maxCoeff(), 1e-8 * g0.cwiseAbs().maxCoeff());
}

TEST(SmoothInputs, RatePenaltyAddsExactlyRhoTimesTheSquaredSteps) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(31);
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic}) {
    OcpSpec plain = base_spec(f);
    plain.cost = cost;
    plain.mu = 1e-7;
    OcpSpec rated = plain;
    rated.input_rate_weight_J = 2.5;
    ModalOcp a(f.model, plain), b(f.model, rated);
    EXPECT_FALSE(a.has_smoothing());
    EXPECT_TRUE(b.has_smoothing());
    const int m = a.n_inputs();
    const Eigen::MatrixXd v = random_inputs(m, plain.n_steps, rng);
    const Eigen::VectorXd prev_v = 0.7 * random_inputs(m, 1, rng);
    const Eigen::VectorXd prev_N = f.model.u_max.cwiseProduct(prev_v);
    const double J0 = a.objective(f.model.x0, v);
    EXPECT_NEAR(b.objective(f.model.x0, v, nullptr, {}, prev_N) - J0, 2.5 * rate_sum(v, prev_v),
                1e-10 * std::max(1.0, std::abs(J0)));
    // Without a previous command u_-1 = 0.
    EXPECT_NEAR(b.objective(f.model.x0, v) - J0, 2.5 * rate_sum(v, Eigen::VectorXd::Zero(m)),
                1e-10 * std::max(1.0, std::abs(J0)));
    // The paper's problem ignores a previous command.
    EXPECT_EQ(a.objective(f.model.x0, v, nullptr, {}, prev_N), J0);
    expect_exact_derivatives(b, f.model, {}, prev_N, rng);
  }
  EXPECT_THROW(ModalOcp(f.model, [&] { OcpSpec s = base_spec(f); s.input_rate_weight_J = -1.0; return s; }()),
               std::invalid_argument);
}

// sum_{k<N-1} |v_k+1 - 2 v_k + v_k-1|^2 with v_-1 = prev (scaled).
double acceleration_sum(const Eigen::MatrixXd& v, const Eigen::VectorXd& prev) {
  double s = 0.0;
  for (Eigen::Index k = 0; k + 1 < v.cols(); ++k)
    s += (v.col(k + 1) - 2.0 * v.col(k) + (k > 0 ? Eigen::VectorXd(v.col(k - 1)) : prev)).squaredNorm();
  return s;
}

TEST(SmoothInputs, AccelerationPenaltyAddsExactlyRho2TimesTheSquaredSecondDifferences) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(43);
  OcpSpec plain = base_spec(f), acc = plain, both = plain;
  acc.input_acceleration_weight_J = 1.5;
  both.input_acceleration_weight_J = 1.5;
  both.input_rate_weight_J = 0.7;
  ModalOcp a(f.model, plain), b(f.model, acc), c(f.model, both);
  EXPECT_TRUE(b.has_smoothing());
  const int m = a.n_inputs();
  const Eigen::MatrixXd v = random_inputs(m, plain.n_steps, rng);
  const Eigen::VectorXd prev_v = 0.6 * random_inputs(m, 1, rng);
  const Eigen::VectorXd prev_N = f.model.u_max.cwiseProduct(prev_v);
  const double J0 = a.objective(f.model.x0, v), tol = 1e-10 * std::max(1.0, std::abs(J0));
  EXPECT_NEAR(b.objective(f.model.x0, v, nullptr, {}, prev_N) - J0, 1.5 * acceleration_sum(v, prev_v), tol);
  EXPECT_NEAR(b.objective(f.model.x0, v) - J0, 1.5 * acceleration_sum(v, Eigen::VectorXd::Zero(m)), tol);
  EXPECT_NEAR(c.objective(f.model.x0, v, nullptr, {}, prev_N) - J0,
              1.5 * acceleration_sum(v, prev_v) + 0.7 * rate_sum(v, prev_v), tol);
  // A ramp costs nothing but its start from u_-1; an odd-even component 16 a^2 per step.
  Eigen::MatrixXd ramp(m, plain.n_steps), alt(m, plain.n_steps);
  for (int k = 0; k < plain.n_steps; ++k) {
    ramp.col(k).setConstant(0.01 * (k + 1));
    alt.col(k).setConstant(k % 2 == 0 ? 0.1 : -0.1);
  }
  EXPECT_NEAR(b.objective(f.model.x0, ramp, nullptr, {}, Eigen::VectorXd::Zero(m)) - a.objective(f.model.x0, ramp), 0.0,
              tol);
  EXPECT_NEAR(b.objective(f.model.x0, alt, nullptr, {}, Eigen::VectorXd::Constant(m, -0.1).cwiseProduct(f.model.u_max)) -
                  a.objective(f.model.x0, alt),
              1.5 * 0.16 * m * (plain.n_steps - 1), tol);
  expect_exact_derivatives(b, f.model, {}, prev_N, rng);
  expect_exact_derivatives(c, f.model, {}, prev_N, rng);
  EXPECT_THROW(ModalOcp(f.model, [&] { OcpSpec s = base_spec(f); s.input_acceleration_weight_J = -1.0; return s; }()),
               std::invalid_argument);
}

// The difference representation: simulated with model/ph_model.hpp's midpoint step (no modal code), its cost
// is sum_k [H(x_k+1) - H(x_k) + h |R^1/2 Q x_k|^2] + h sum_k x_k+1/2^T W x_k+1/2 on the trajectory, i.e. the
// energy change plus the dissipation at the grid states; it differs from the midpoint form by exactly the
// dissipation sampled at the grid points instead of the midpoints.
TEST(SmoothInputs, DifferenceFormIsTheEnergyChangePlusTheGridDissipation) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(37);
  for (const auto& w : {StateWeight::hamiltonian(), StateWeight::dof_subset(f.top_dofs), StateWeight::zero()}) {
    OcpSpec mid = base_spec(f, w), diff = mid;
    diff.supply_form = SupplyForm::kDifference;
    ModalOcp a(f.model, mid), b(f.model, diff);
    const int m = a.n_inputs();
    const Eigen::MatrixXd v = random_inputs(m, mid.n_steps, rng);
    const Eigen::MatrixXd u = f.model.u_max.asDiagonal() * v;
    const auto disc = hil::model::discretise_midpoint(f.model, mid.h_s);
    const Eigen::MatrixXd W = a.physical_weight();
    Eigen::VectorXd x = f.model.x0;
    double J_diff = 0.0, J_mid = 0.0;
    for (int k = 0; k < mid.n_steps; ++k) {
      const Eigen::VectorXd x1 = disc.step(x, u.col(k));
      const Eigen::VectorXd xm = 0.5 * (x + x1);
      const double stage_w = mid.h_s * xm.dot(W * xm);
      J_diff += stage_w + hil::model::hamiltonian(f.model, x1) - hil::model::hamiltonian(f.model, x) +
                mid.h_s * hil::model::dissipated_power(f.model, x);
      J_mid += stage_w + mid.h_s * hil::model::supplied_power(f.model, xm, u.col(k));
      x = x1;
    }
    const double tol = 1e-9 * hil::model::hamiltonian(f.model, f.model.x0);
    EXPECT_NEAR(b.objective(f.model.x0, v), J_diff, tol);
    EXPECT_NEAR(a.objective(f.model.x0, v), J_mid, tol);
    EXPECT_GT(std::abs(J_diff - J_mid), 1e3 * tol);  // the two forms are different functions
    expect_exact_derivatives(b, f.model, {}, {}, rng);
    // The odd-even state x_k ~ (-1)^k xi: invisible to the midpoint form's stage cost, not to this one.
  }
  // With a cylinder lag and the rate term at once.
  OcpSpec both = base_spec(f);
  both.supply_form = SupplyForm::kDifference;
  both.input_rate_weight_J = 0.5;
  both.actuator_time_constants_s.assign(static_cast<size_t>(f.model.n_inputs()), 0.02);
  ModalOcp c(f.model, both);
  expect_exact_derivatives(c, f.model, 0.5 * f.model.u_max, 0.3 * f.model.u_max, rng);
  OcpSpec lq = base_spec(f);
  lq.cost = ControlCost::kQuadratic;
  lq.mu = 1e-7;
  lq.supply_form = SupplyForm::kDifference;
  EXPECT_THROW(ModalOcp(f.model, lq), std::invalid_argument);
  EXPECT_THROW(c.adjoint_trajectory(f.model.x0, Eigen::MatrixXd::Zero(c.n_inputs(), both.n_steps)), std::logic_error);
}

// The odd-even input sequence u_k = (-1)^k a: the rate term charges it rho 4 a^2 per step, and the difference
// form sees the grid-state oscillation it drives (a damped frame: positive grid dissipation) where the midpoint
// form's stage cost sees only its small midpoints.
TEST(SmoothInputs, BothTermsChargeAnOddEvenInput) {
  const auto f = test::make_shear_frame();
  OcpSpec mid = base_spec(f, StateWeight::zero()), diff = mid, rated = mid;
  diff.supply_form = SupplyForm::kDifference;
  rated.input_rate_weight_J = 1.0;
  ModalOcp a(f.model, mid), b(f.model, diff), c(f.model, rated);
  const int m = a.n_inputs(), N = mid.n_steps;
  Eigen::MatrixXd v(m, N);
  for (int k = 0; k < N; ++k) v.col(k).setConstant(k % 2 == 0 ? 0.2 : -0.2);
  const Eigen::VectorXd rest = Eigen::VectorXd::Zero(2 * a.n_modes());  // from rest: the cost is the input's alone
  EXPECT_NEAR(c.objective(rest, v) - a.objective(rest, v), 1.0 * (0.04 * m + (N - 1) * 0.16 * m), 1e-9);
  EXPECT_GT(b.objective(rest, v), 1.5 * a.objective(rest, v));
}

// The options off: the same numbers, to the last bit, as a spec that never heard of them; and the controller
// with zero weights, a zero filter time constant (with and without "in prediction") gives the same commands.
TEST(SmoothInputs, OptionsOffAreThePaperProblemBitForBit) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(41);
  OcpSpec plain = base_spec(f), off = plain;
  off.supply_form = SupplyForm::kMidpoint;
  off.input_rate_weight_J = 0.0;
  ModalOcp a(f.model, plain), b(f.model, off);
  const Eigen::MatrixXd v = random_inputs(a.n_inputs(), plain.n_steps, rng);
  Eigen::MatrixXd ga, gb;
  EXPECT_EQ(a.objective(f.model.x0, v, &ga), b.objective(f.model.x0, v, &gb, {}, f.model.u_max));  // u_-1 ignored
  EXPECT_EQ((ga - gb).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((a.explicit_hessian() - b.explicit_hessian()).cwiseAbs().maxCoeff(), 0.0);
  const auto sa = OcpSolver(a).solve(f.model.x0), sb = OcpSolver(b).solve(f.model.x0, {}, {}, {}, f.model.u_max);
  EXPECT_EQ((sa.v - sb.v).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(sa.objective, sb.objective);

  MpcConfig cfg;
  cfg.horizon_steps = 20;
  MpcConfig zero = cfg;
  zero.input_rate_weight_J = 0.0;
  zero.input_filter_time_constant_s = 0.0;
  zero.input_filter_in_prediction = true;
  MpcController c1(f.model, cfg), c2(f.model, zero);
  const auto disc = hil::model::discretise_midpoint(f.model, cfg.control_period_s);
  Eigen::VectorXd x = f.model.x0;
  for (int k = 0; k < 15; ++k) {
    const auto s1 = c1.step(x), s2 = c2.step(x);
    ASSERT_EQ((s1.force_N - s2.force_N).cwiseAbs().maxCoeff(), 0.0) << "period " << k;
    x = disc.step(x, s1.force_N);
  }
}

// The command filter: c_k = b c_k-1 + (1 - b) u_k with b = exp(-h / tau_f), u_k the plan's first command;
// with the filter in the prediction the plan's predicted first force is the command sent.
TEST(SmoothInputs, CommandFilterIsTheFirstOrderLowPass) {
  const auto f = test::make_shear_frame();
  for (bool in_prediction : {false, true}) {
    MpcConfig cfg;
    cfg.horizon_steps = 20;
    cfg.input_filter_time_constant_s = 0.03;
    cfg.input_filter_in_prediction = in_prediction;
    MpcController mpc(f.model, cfg);
    const double b = std::exp(-cfg.control_period_s / 0.03);
    const auto disc = hil::model::discretise_midpoint(f.model, cfg.control_period_s);
    Eigen::VectorXd x = f.model.x0, c = Eigen::VectorXd::Zero(f.model.n_inputs());
    for (int k = 0; k < 12; ++k) {
      const auto step = mpc.step(x);
      const Eigen::VectorXd u = step.solution.u_N.col(0);
      const Eigen::VectorXd expected = b * c + (1.0 - b) * u;
      EXPECT_LE((step.force_N - expected).cwiseAbs().maxCoeff(), 1e-9 * f.model.u_max.maxCoeff()) << k;
      for (int i = 0; i < f.model.n_inputs(); ++i) EXPECT_LE(std::abs(step.force_N(i)), f.model.u_max(i));
      c = step.force_N;
      x = disc.step(x, step.force_N);
    }
  }
  // A recorded command (a repeated one) becomes the filter's state.
  MpcConfig cfg;
  cfg.horizon_steps = 20;
  cfg.input_filter_time_constant_s = 0.03;
  MpcController mpc(f.model, cfg);
  const Eigen::VectorXd held = 0.5 * f.model.u_max;
  mpc.record_command(held);
  const auto step = mpc.step(f.model.x0);
  const double b = std::exp(-cfg.control_period_s / 0.03);
  EXPECT_LE((step.force_N - (b * held + (1.0 - b) * step.solution.u_N.col(0))).cwiseAbs().maxCoeff(),
            1e-9 * f.model.u_max.maxCoeff());
  // In the prediction it needs ideal actuators and no delay.
  cfg.input_filter_in_prediction = true;
  cfg.command_delay_periods = 1;
  EXPECT_THROW(MpcController(f.model, cfg), std::invalid_argument);
  cfg.command_delay_periods = 0;
  cfg.actuator_time_constants_s.assign(static_cast<size_t>(f.model.n_inputs()), 0.01);
  EXPECT_THROW(MpcController(f.model, cfg), std::invalid_argument);
  cfg.actuator_time_constants_s.clear();
  cfg.input_filter_time_constant_s = -1.0;
  EXPECT_THROW(MpcController(f.model, cfg), std::invalid_argument);
}

// The controller's rate term ties the first command to the previous period's planned first command: the
// reported objective is the OCP's with that u_-1 (zero in the first period).
TEST(SmoothInputs, ControllerRateTermUsesThePreviousPlannedCommand) {
  const auto f = test::make_shear_frame();
  MpcConfig cfg;
  cfg.horizon_steps = 20;
  cfg.input_rate_weight_J = 3.0;
  cfg.solver.kkt_tol_rel = 1e-10;
  MpcController mpc(f.model, cfg);
  OcpSpec spec;
  spec.h_s = cfg.control_period_s;
  spec.n_steps = cfg.horizon_steps;
  spec.input_rate_weight_J = 3.0;
  ModalOcp ocp(f.model, spec);
  const auto disc = hil::model::discretise_midpoint(f.model, cfg.control_period_s);
  Eigen::VectorXd x = f.model.x0, prev = Eigen::VectorXd::Zero(f.model.n_inputs());
  for (int k = 0; k < 5; ++k) {
    const auto step = mpc.step(x);
    const double J = ocp.objective(x, step.solution.v, nullptr, {}, prev);
    EXPECT_NEAR(step.solution.objective, J, 1e-9 * std::max(1.0, std::abs(J))) << k;
    if (k > 0) EXPECT_GT(std::abs(ocp.objective(x, step.solution.v) - J), 1e-6) << k;
    prev = step.force_N;
    x = disc.step(x, step.force_N);
  }
}

}  // namespace
}  // namespace hil::mpc
