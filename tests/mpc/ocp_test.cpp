// ModalOcp: the modal, condensed form of the OCP is the same function as the physical midpoint problem,
// its gradient and Hessian products are exact, and OcpSolver reaches a KKT point.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace hil::mpc {
namespace {

using hil::model::PhModel;

using test::physical_cost;  // tests/mpc/synthetic_models.hpp

// A general block weight p^T Wp p + q^T Wq q: the S-rows and columns of Q (the "state-block" reading of the
// top-storey weight) plus a rank-one momentum term on another DOF.
StateWeight state_block_weight(const test::SyntheticFrame& f) {
  test::StateBlocks b = test::top_storey_blocks(f);
  b.Wp(0, 0) += 2.0 * f.model.M.inverse()(0, 0);
  return StateWeight::state_blocks(b.Wp, b.Wq);
}

std::vector<OcpSpec> specs(const test::SyntheticFrame& f) {
  std::vector<OcpSpec> s;
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic})
    for (const auto& w : {StateWeight::hamiltonian(), StateWeight::dof_subset(f.top_dofs), StateWeight::zero(),
                          state_block_weight(f)}) {
      OcpSpec spec;
      spec.h_s = 0.01;
      spec.n_steps = 40;
      spec.cost = cost;
      spec.mu = 1e-7;
      spec.weight = w;
      s.push_back(spec);
    }
  return s;
}

TEST(ModalOcp, ObjectiveEqualsThePhysicalMidpointCost) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const auto& spec : specs(f)) {
    ModalOcp ocp(f.model, spec);
    Eigen::MatrixXd v = Eigen::MatrixXd::NullaryExpr(ocp.n_inputs(), spec.n_steps, [&] { return U(rng); });
    const Eigen::MatrixXd u = f.model.u_max.asDiagonal() * v;
    const double J_phys = physical_cost(f.model, spec, ocp.physical_weight(), u);
    const double J_modal = ocp.objective(f.model.x0, v);
    EXPECT_NEAR(J_modal, J_phys, 1e-9 * std::max(1.0, std::abs(J_phys)) + 1e-9 * hil::model::hamiltonian(f.model, f.model.x0));
  }
}

TEST(ModalOcp, GradientAndHessianProductsAreExact) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const auto& spec : specs(f)) {
    ModalOcp ocp(f.model, spec);
    const int m = ocp.n_inputs(), N = spec.n_steps;
    Eigen::MatrixXd v = Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); });
    Eigen::MatrixXd s = Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); });
    Eigen::MatrixXd g, g2, Hs;
    const double J = ocp.objective(f.model.x0, v, &g);
    ocp.objective(f.model.x0, v + s, &g2);
    ocp.hessian_times(s, &Hs);
    // Quadratic: J(v+s) = J + g.s + 1/2 s.Hs exactly, and g(v+s) - g(v) = H s.
    const double J2 = ocp.objective(f.model.x0, v + s);
    const double scale = std::abs(J) + std::abs(J2) + 1.0;
    EXPECT_NEAR(J2, J + (g.array() * s.array()).sum() + 0.5 * (s.array() * Hs.array()).sum(), 1e-9 * scale);
    EXPECT_LE((g2 - g - Hs).cwiseAbs().maxCoeff(), 1e-9 * (Hs.cwiseAbs().maxCoeff() + g.cwiseAbs().maxCoeff()));
    // Diagonal blocks: H e_j restricted to step k.
    for (int k : {0, N / 2, N - 1}) {
      for (int j : {0, m - 1}) {
        Eigen::MatrixXd e = Eigen::MatrixXd::Zero(m, N), He;
        e(j, k) = 1.0;
        ocp.hessian_times(e, &He);
        EXPECT_LE((He.col(k) - ocp.hessian_block(k).col(j)).cwiseAbs().maxCoeff(),
                  1e-9 * ocp.hessian_block(k).cwiseAbs().maxCoeff());
      }
    }
  }
}

TEST(ModalOcp, RejectsNonProportionalDamping) {
  auto f = test::make_shear_frame();
  const int n = f.model.n_dof();
  Eigen::MatrixXd D = f.model.D;
  D(0, 0) *= 3.0;
  const auto model = hil::model::make_ph_model(f.model.M, D, f.model.K, f.model.Fu);
  PhModel m2 = model;
  m2.u_max = f.model.u_max;
  (void)n;
  EXPECT_THROW(ModalOcp(m2, OcpSpec{}), std::invalid_argument);
}

TEST(OcpSolver, ReachesAKktPointAndBeatsFeasiblePerturbations) {
  const auto f = test::make_shear_frame();
  for (const auto& spec : specs(f)) {
    ModalOcp ocp(f.model, spec);
    OcpSolver solver(ocp);
    const auto sol = solver.solve(f.model.x0);
    EXPECT_TRUE(sol.converged) << sol.status;
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> U(-0.05, 0.05);
    for (int t = 0; t < 5; ++t) {
      Eigen::MatrixXd v = (sol.v + Eigen::MatrixXd::NullaryExpr(sol.v.rows(), sol.v.cols(), [&] { return U(rng); }))
                              .cwiseMax(-1.0)
                              .cwiseMin(1.0);
      EXPECT_GE(ocp.objective(f.model.x0, v), sol.objective - 1e-9 * std::abs(sol.objective));
    }
    // Warm start from the solution: converged immediately.
    const auto again = solver.solve(f.model.x0, sol.v);
    EXPECT_TRUE(again.converged);
    EXPECT_LE(again.iterations, 1);
  }
}

TEST(ModalOcp, ExplicitFormIsTheHessianAndTheUnconstrainedMinimiser) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const auto& spec : specs(f)) {
    ModalOcp ocp(f.model, spec);
    ASSERT_TRUE(ocp.has_explicit_form());
    const int m = ocp.n_inputs(), N = spec.n_steps;
    const Eigen::Index nv = ocp.n_variables();
    Eigen::MatrixXd s = Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); }), Hs;
    ocp.hessian_times(s, &Hs);
    const Eigen::VectorXd Hs_explicit = ocp.explicit_hessian() * Eigen::Map<const Eigen::VectorXd>(s.data(), nv);
    EXPECT_LE((Hs_explicit - Eigen::Map<const Eigen::VectorXd>(Hs.data(), nv)).cwiseAbs().maxCoeff(),
              1e-10 * Hs.cwiseAbs().maxCoeff());
    const Eigen::MatrixXd I = ocp.explicit_hessian() * ocp.explicit_hessian_inverse();
    EXPECT_LE((I - Eigen::MatrixXd::Identity(nv, nv)).cwiseAbs().maxCoeff(), 1e-6);
    // The gradient vanishes at the unconstrained minimiser, and g0 is the gradient at zero.
    Eigen::VectorXd v_unc, g0;
    ocp.unconstrained_minimiser(f.model.x0, &v_unc);
    ocp.gradient_at_zero(f.model.x0, &g0);
    Eigen::MatrixXd g, gz;
    ocp.objective(f.model.x0, Eigen::Map<const Eigen::MatrixXd>(v_unc.data(), m, N), &g);
    ocp.objective(f.model.x0, Eigen::MatrixXd::Zero(m, N), &gz);
    EXPECT_LE((Eigen::Map<const Eigen::VectorXd>(gz.data(), nv) - g0).cwiseAbs().maxCoeff(), 1e-10 * g0.cwiseAbs().maxCoeff());
    EXPECT_LE(g.cwiseAbs().maxCoeff(), 1e-8 * g0.cwiseAbs().maxCoeff());
  }
  // Too many variables: no explicit form, and the accessors say so.
  OcpSpec big = specs(f).front();
  big.explicit_max_variables = 10;
  ModalOcp ocp(f.model, big);
  EXPECT_FALSE(ocp.has_explicit_form());
  EXPECT_THROW(ocp.explicit_hessian(), std::logic_error);
}

// The active-set method on the explicit form and GPCG alone reach the same solution, cold and warm.
TEST(OcpSolver, ActiveSetMethodAgreesWithGpcg) {
  const auto f = test::make_shear_frame();
  for (const auto& spec : specs(f)) {
    ModalOcp ocp(f.model, spec);
    OcpSolverOptions gpcg_only;
    gpcg_only.use_explicit_form = false;
    OcpSolver as_solver(ocp), gpcg_solver(ocp, gpcg_only);
    const auto a = as_solver.solve(f.model.x0);
    const auto b = gpcg_solver.solve(f.model.x0);
    ASSERT_TRUE(a.converged) << a.status;
    ASSERT_TRUE(b.converged) << b.status;
    EXPECT_GT(a.active_set_iterations, 0);
    EXPECT_EQ(b.active_set_iterations, 0);
    const double scale = std::max(std::abs(b.objective), hil::model::hamiltonian(f.model, f.model.x0));
    EXPECT_LE(std::abs(a.objective - b.objective), 1e-8 * scale);
    EXPECT_LE((a.v - b.v).cwiseAbs().maxCoeff(), 1e-3);
    EXPECT_LE(a.hessian_products, b.hessian_products);
    // Receding horizon: one step of the plant, then warm starts from the shifted plans.
    const auto plant = hil::model::discretise_midpoint(f.model, spec.h_s);
    const Eigen::VectorXd x1 = plant.step(f.model.x0, a.u_N.col(0));
    const auto a1 = as_solver.solve(x1, shift_inputs(a.v));
    const auto b1 = gpcg_solver.solve(x1, shift_inputs(b.v));
    ASSERT_TRUE(a1.converged && b1.converged);
    EXPECT_LE(std::abs(a1.objective - b1.objective), 1e-8 * scale);
    EXPECT_LE((a1.v - b1.v).cwiseAbs().maxCoeff(), 1e-3);
  }
}

// An input held at zero (fixed_inputs) is the same problem as the model without that column of F_u, on
// both paths.
TEST(OcpSolver, FixedInputIsTheModelWithoutThatActuator) {
  const auto f = test::make_shear_frame();
  const int fixed = 3;
  auto reduced = f.model;
  reduced.Fu.col(fixed).setZero();
  reduced.B.col(fixed).setZero();
  for (const auto& spec : specs(f)) {
    ModalOcp full(f.model, spec), without(reduced, spec);
    std::vector<bool> mask(static_cast<size_t>(full.n_inputs()), false);
    mask[fixed] = true;
    for (bool use_explicit : {true, false}) {
      OcpSolverOptions o;
      o.use_explicit_form = use_explicit;
      OcpSolver s_full(full, o), s_without(without, o);
      const auto a = s_full.solve(f.model.x0, Eigen::MatrixXd::Ones(full.n_inputs(), spec.n_steps), mask);
      const auto b = s_without.solve(f.model.x0);
      ASSERT_TRUE(a.converged) << a.status;
      ASSERT_TRUE(b.converged) << b.status;
      EXPECT_EQ(a.v.row(fixed).cwiseAbs().maxCoeff(), 0.0);
      const double scale = std::max(std::abs(b.objective), hil::model::hamiltonian(f.model, f.model.x0));
      EXPECT_LE(std::abs(a.objective - b.objective), 1e-8 * scale) << (use_explicit ? "explicit" : "GPCG");
      Eigen::MatrixXd va = a.v, vb = b.v;
      va.row(fixed).setZero();
      vb.row(fixed).setZero();
      EXPECT_LE((va - vb).cwiseAbs().maxCoeff(), 1e-3) << (use_explicit ? "explicit" : "GPCG");
    }
  }
}

// ---- Cylinder force lag (mpc/ocp.hpp, docs/mpc.md "Cylinder dynamics and command delay") ----

// Per-input time constants: mixed, one ideal input (tau = 0) among them.
std::vector<double> lag_taus(int m) {
  std::vector<double> t(static_cast<size_t>(m));
  for (int i = 0; i < m; ++i) t[static_cast<size_t>(i)] = i == 1 ? 0.0 : 0.005 + 0.01 * (i % 4);
  return t;
}

std::vector<OcpSpec> lag_specs(const test::SyntheticFrame& f) {
  std::vector<OcpSpec> s;
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic})
    for (const auto& w : {StateWeight::hamiltonian(), StateWeight::dof_subset(f.top_dofs)}) {
      OcpSpec spec;
      spec.h_s = 0.01;
      spec.n_steps = 30;
      spec.cost = cost;
      spec.mu = 1e-7;
      spec.weight = w;
      spec.actuator_time_constants_s = lag_taus(f.model.n_inputs());
      s.push_back(spec);
    }
  return s;
}

// The augmented system simulated directly, independent of the modal code: each cylinder's force by the exact
// solution of tau f' = u - f over one period (as cylinder_sim steps it, actuator_gw/cylinder_dynamics.hpp,
// without the rate limit), held over the period; the structure by model/ph_model.hpp's midpoint step driven
// by that force; the cost in the paper's form with the supplied energy of the force that acts, f^T y.
struct AugmentedRun {
  double J = 0.0;
  Eigen::MatrixXd forces;
};
AugmentedRun simulate_augmented(const PhModel& model, const OcpSpec& spec, const Eigen::MatrixXd& W,
                                const Eigen::MatrixXd& u, const Eigen::VectorXd& f_init) {
  const auto disc = hil::model::discretise_midpoint(model, spec.h_s);
  Eigen::VectorXd x = model.x0, f = f_init;
  AugmentedRun r;
  r.forces.resize(u.rows(), u.cols());
  for (int k = 0; k < spec.n_steps; ++k) {
    for (int i = 0; i < u.rows(); ++i) {
      const double tau = spec.actuator_time_constants_s[static_cast<size_t>(i)];
      const double reach = tau > 0.0 ? 1.0 - std::exp(-spec.h_s / tau) : 1.0;
      f(i) += (u(i, k) - f(i)) * reach;
    }
    r.forces.col(k) = f;
    const Eigen::VectorXd x1 = disc.step(x, f);
    const Eigen::VectorXd xm = 0.5 * (x + x1);
    r.J += spec.h_s * xm.dot(W * xm);
    if (spec.cost == ControlCost::kSuppliedEnergy)
      r.J += spec.h_s * hil::model::supplied_power(model, xm, f);  // f^T y: the force that acts
    else
      r.J += spec.h_s * spec.mu * u.col(k).squaredNorm();        // the command's mu |u|^2
    x = x1;
  }
  return r;
}

TEST(ModalOcpLag, ObjectiveEqualsADirectSimulationOfTheAugmentedSystem) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const auto& spec : lag_specs(f)) {
    ModalOcp ocp(f.model, spec);
    ASSERT_TRUE(ocp.has_actuator_lag());
    const int m = ocp.n_inputs();
    const Eigen::MatrixXd v = Eigen::MatrixXd::NullaryExpr(m, spec.n_steps, [&] { return U(rng); });
    const Eigen::VectorXd f0 = f.model.u_max.cwiseProduct(Eigen::VectorXd::NullaryExpr(m, [&] { return U(rng); }));
    const Eigen::MatrixXd u = f.model.u_max.asDiagonal() * v;
    const AugmentedRun direct = simulate_augmented(f.model, spec, ocp.physical_weight(), u, f0);
    const double tol = 1e-9 * std::max(1.0, std::abs(direct.J)) + 1e-9 * hil::model::hamiltonian(f.model, f.model.x0);
    EXPECT_NEAR(ocp.objective(f.model.x0, v, nullptr, f0), direct.J, tol);
    EXPECT_LE((ocp.acting_forces(v, f0) - direct.forces).cwiseAbs().maxCoeff(), 1e-9 * f.model.u_max.maxCoeff());
    // The cost is that of the acting force: with u^T y instead (ideal actuators) it differs.
    OcpSpec ideal = spec;
    ideal.actuator_time_constants_s.clear();
    if (spec.cost == ControlCost::kSuppliedEnergy) {
      EXPECT_GT(std::abs(ModalOcp(f.model, ideal).objective(f.model.x0, v) - direct.J), 1e3 * tol);
    }
    // The simulate() helper (the command delay's prediction) is the same midpoint model.
    const auto disc = hil::model::discretise_midpoint(f.model, spec.h_s);
    Eigen::VectorXd x = f.model.x0;
    for (int k = 0; k < 3; ++k) x = disc.step(x, direct.forces.col(k));
    EXPECT_LE((ocp.simulate(f.model.x0, direct.forces.leftCols(3)) - x).cwiseAbs().maxCoeff(),
              1e-9 * f.model.x0.cwiseAbs().maxCoeff());
  }
}

TEST(ModalOcpLag, GradientHessianBlocksAndExplicitFormAreExact) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const auto& spec : lag_specs(f)) {
    ModalOcp ocp(f.model, spec);
    ASSERT_TRUE(ocp.has_explicit_form());
    const int m = ocp.n_inputs(), N = spec.n_steps;
    const Eigen::Index nv = ocp.n_variables();
    const Eigen::MatrixXd v = Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); });
    const Eigen::MatrixXd s = Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); });
    const Eigen::VectorXd f0 = 0.5 * f.model.u_max.cwiseProduct(Eigen::VectorXd::NullaryExpr(m, [&] { return U(rng); }));
    Eigen::MatrixXd g, g2, Hs;
    const double J = ocp.objective(f.model.x0, v, &g, f0);
    const double J2 = ocp.objective(f.model.x0, v + s, &g2, f0);
    ocp.hessian_times(s, &Hs);
    const double scale = std::abs(J) + std::abs(J2) + 1.0;
    EXPECT_NEAR(J2, J + (g.array() * s.array()).sum() + 0.5 * (s.array() * Hs.array()).sum(), 1e-9 * scale);
    EXPECT_LE((g2 - g - Hs).cwiseAbs().maxCoeff(), 1e-9 * (Hs.cwiseAbs().maxCoeff() + g.cwiseAbs().maxCoeff()));
    for (int k : {0, N / 2, N - 1})
      for (int j : {0, 1, m - 1}) {
        Eigen::MatrixXd e = Eigen::MatrixXd::Zero(m, N), He;
        e(j, k) = 1.0;
        ocp.hessian_times(e, &He);
        EXPECT_LE((He.col(k) - ocp.hessian_block(k).col(j)).cwiseAbs().maxCoeff(),
                  1e-9 * ocp.hessian_block(k).cwiseAbs().maxCoeff());
      }
    // Explicit form with the initial force as an affine offset: g0(x0, f0) and the unconstrained minimiser.
    Eigen::VectorXd g0, v_unc;
    ocp.gradient_at_zero(f.model.x0, &g0, f0);
    ocp.unconstrained_minimiser(f.model.x0, &v_unc, f0);
    Eigen::MatrixXd gz, gu;
    ocp.objective(f.model.x0, Eigen::MatrixXd::Zero(m, N), &gz, f0);
    ocp.objective(f.model.x0, Eigen::Map<const Eigen::MatrixXd>(v_unc.data(), m, N), &gu, f0);
    EXPECT_LE((Eigen::Map<const Eigen::VectorXd>(gz.data(), nv) - g0).cwiseAbs().maxCoeff(), 1e-10 * g0.cwiseAbs().maxCoeff());
    EXPECT_LE(gu.cwiseAbs().maxCoeff(), 1e-8 * g0.cwiseAbs().maxCoeff());
  }
}

// tau = 0 everywhere is today's problem exactly: the same numbers to the last bit.
TEST(ModalOcpLag, ZeroTimeConstantsAreTheIdealProblemBitForBit) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(19);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  OcpSpec ideal = specs(f).front(), zero = ideal;
  zero.actuator_time_constants_s.assign(static_cast<size_t>(f.model.n_inputs()), 0.0);
  ModalOcp a(f.model, ideal), b(f.model, zero);
  EXPECT_FALSE(b.has_actuator_lag());
  const Eigen::MatrixXd v = Eigen::MatrixXd::NullaryExpr(a.n_inputs(), ideal.n_steps, [&] { return U(rng); });
  Eigen::MatrixXd ga, gb;
  EXPECT_EQ(a.objective(f.model.x0, v, &ga), b.objective(f.model.x0, v, &gb, f.model.u_max));  // f0 ignored
  EXPECT_EQ((ga - gb).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((a.explicit_hessian() - b.explicit_hessian()).cwiseAbs().maxCoeff(), 0.0);
  const auto sa = OcpSolver(a).solve(f.model.x0), sb = OcpSolver(b).solve(f.model.x0, {}, {}, f.model.u_max);
  EXPECT_EQ((sa.v - sb.v).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(sa.objective, sb.objective);
  EXPECT_THROW(ModalOcp(f.model, [&] { OcpSpec s = ideal; s.actuator_time_constants_s = {0.01}; return s; }()),
               std::invalid_argument);
  EXPECT_THROW(ModalOcp(f.model, [&] {
                 OcpSpec s = ideal;
                 s.actuator_time_constants_s.assign(static_cast<size_t>(f.model.n_inputs()), -0.01);
                 return s;
               }()),
               std::invalid_argument);
}

// The solution's acting forces stay within the limits from an initial force in the box (first-order lag of a
// boxed command), on both solver paths; and the lag-aware optimum beats the ideal plan applied to the lag.
TEST(OcpSolverLag, ForcesStayWithinLimitsAndTheLagAwarePlanIsBetter) {
  const auto f = test::make_shear_frame();
  const OcpSpec spec = lag_specs(f).front();
  ModalOcp ocp(f.model, spec);
  OcpSpec ideal_spec = spec;
  ideal_spec.actuator_time_constants_s.clear();
  ModalOcp ideal(f.model, ideal_spec);
  const Eigen::VectorXd f0 = -f.model.u_max;  // at the bound, the wrong way
  for (bool use_explicit : {true, false}) {
    OcpSolverOptions o;
    o.use_explicit_form = use_explicit;
    const auto sol = OcpSolver(ocp, o).solve(f.model.x0, {}, {}, f0);
    ASSERT_TRUE(sol.converged) << sol.status;
    EXPECT_GT(sol.active_bounds, 0);
    const Eigen::MatrixXd F = ocp.acting_forces(sol.v, f0);
    for (int i = 0; i < F.rows(); ++i)
      EXPECT_LE(F.row(i).cwiseAbs().maxCoeff(), f.model.u_max(i) * (1.0 + 1e-12));
    const auto plan = OcpSolver(ideal, o).solve(f.model.x0);
    EXPECT_LT(sol.objective, ocp.objective(f.model.x0, plan.v, nullptr, f0));
  }
}

}  // namespace
}  // namespace hil::mpc
