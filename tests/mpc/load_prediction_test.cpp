// Persistent loads (docs/mpc.md, "Persistent loads"; mpc/ocp.hpp, mpc/mpc_controller.hpp): the prediction with a
// constant load is the physical midpoint problem with that load (against a direct simulation independent of the
// modal code), the shifted energy vanishes at the loaded equilibrium, the derivatives and the explicit form's load
// gains are exact, the load observer recovers a load of the model exactly, and with the option off every number
// is the paper's problem's bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "model/ph_model.hpp"
#include "mpc/mpc_controller.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace hil::mpc {
namespace {

using hil::model::PhModel;

Eigen::MatrixXd random_inputs(int m, int N, std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  return Eigen::MatrixXd::NullaryExpr(m, N, [&] { return U(rng); });
}

// A lateral load on every storey (N), not proportional to the frame's initial deflection.
Eigen::VectorXd storey_load(const PhModel& model, double size_N) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(model.n_dof());
  for (int i = 0; i < model.n_dof(); ++i) f[i] = size_N * (i % 2 == 0 ? 1.0 + 0.3 * i : -0.2 * i);
  return f;
}

OcpSpec load_spec(ControlCost cost, StateWeight w, LoadReference ref) {
  OcpSpec spec;
  spec.h_s = 0.01;
  spec.n_steps = 30;
  spec.cost = cost;
  spec.mu = 1e-7;
  spec.weight = w;
  spec.load_prediction = true;
  spec.load_reference = ref;
  return spec;
}


TEST(LoadPrediction, ObjectiveEqualsThePhysicalMidpointCostWithTheLoad) {
  const auto f = test::make_shear_frame();
  const Eigen::VectorXd load = storey_load(f.model, 2e4);
  std::mt19937 rng(41);
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic})
    for (const auto& w : {StateWeight::hamiltonian(), StateWeight::dof_subset(f.top_dofs)})
      for (auto ref : {LoadReference::kZero, LoadReference::kLoadedEquilibrium}) {
        ModalOcp ocp(f.model, load_spec(cost, w, ref));
        const Eigen::MatrixXd v = random_inputs(ocp.n_inputs(), ocp.n_steps(), rng);
        const Eigen::VectorXd r = ref == LoadReference::kZero ? Eigen::VectorXd::Zero(f.model.n_state())
                                                              : ocp.loaded_equilibrium(load);
        const double J_phys = test::physical_cost(f.model, ocp.spec(), ocp.physical_weight(),
                                                      f.model.u_max.asDiagonal() * v, load, r);
        const double J = ocp.objective(f.model.x0, v, nullptr, {}, {}, load);
        EXPECT_NEAR(J, J_phys, 1e-9 * (std::abs(J_phys) + hil::model::hamiltonian(f.model, f.model.x0) + 1.0))
            << "cost " << static_cast<int>(cost) << ", reference " << static_cast<int>(ref);
      }
}

TEST(LoadPrediction, TheShiftedEnergyVanishesAtTheLoadedEquilibrium) {
  const auto f = test::make_shear_frame();
  const Eigen::VectorXd load = storey_load(f.model, 2e4);
  ModalOcp eq(f.model, load_spec(ControlCost::kSuppliedEnergy, StateWeight::hamiltonian(), LoadReference::kLoadedEquilibrium));
  ModalOcp zero(f.model, load_spec(ControlCost::kSuppliedEnergy, StateWeight::hamiltonian(), LoadReference::kZero));
  const Eigen::VectorXd xs = eq.loaded_equilibrium(load);
  // x* = (0, K^-1 f), and a fixed point of the loaded midpoint step.
  EXPECT_LE(xs.head(f.model.n_dof()).cwiseAbs().maxCoeff(), 1e-12 * xs.cwiseAbs().maxCoeff());
  EXPECT_LE((f.model.K * xs.tail(f.model.n_dof()) - load).cwiseAbs().maxCoeff(), 1e-8 * load.cwiseAbs().maxCoeff());
  const Eigen::MatrixXd none = Eigen::MatrixXd::Zero(eq.n_inputs(), 20);
  EXPECT_LE((eq.simulate(xs, none, load) - xs).cwiseAbs().maxCoeff(), 1e-10 * xs.cwiseAbs().maxCoeff());
  // Resting at x* with no input: nothing supplied, no energy about x*: the shifted problem's cost is 0, and the
  // reference-zero cost is the state weight alone, T x*^T W x* = T 2 H(x*).
  const Eigen::MatrixXd v0 = Eigen::MatrixXd::Zero(eq.n_inputs(), eq.n_steps());
  const double Hs = hil::model::hamiltonian(f.model, xs);
  EXPECT_NEAR(eq.objective(xs, v0, nullptr, {}, {}, load), 0.0, 1e-12 * Hs);
  const double T = eq.n_steps() * eq.spec().h_s;
  EXPECT_NEAR(zero.objective(xs, v0, nullptr, {}, {}, load), T * 2.0 * Hs, 1e-10 * Hs);
  // ... while the paper's prediction (no load) sees the spring-back from x*: energy it can withdraw.
  ModalOcp paper(f.model, load_spec(ControlCost::kSuppliedEnergy, StateWeight::hamiltonian(), LoadReference::kZero));
  OcpSolver solver(paper);
  EXPECT_LT(solver.solve(xs).objective, solver.solve(xs, {}, {}, {}, {}, load).objective);
}

TEST(LoadPrediction, DerivativesAndTheExplicitLoadGainsAreExact) {
  const auto f = test::make_shear_frame();
  const Eigen::VectorXd load = storey_load(f.model, 2e4);
  std::mt19937 rng(43);
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic})
    for (auto ref : {LoadReference::kZero, LoadReference::kLoadedEquilibrium})
      for (bool lag : {false, true}) {
        OcpSpec spec = load_spec(cost, StateWeight::dof_subset(f.top_dofs), ref);
        if (lag) spec.actuator_time_constants_s.assign(static_cast<size_t>(f.model.n_inputs()), 0.02);
        ModalOcp ocp(f.model, spec);
        const int m = ocp.n_inputs(), N = ocp.n_steps();
        const Eigen::Index nv = ocp.n_variables();
        const Eigen::VectorXd f0 = lag ? Eigen::VectorXd(0.3 * f.model.u_max) : Eigen::VectorXd();
        const Eigen::MatrixXd v = random_inputs(m, N, rng), s = random_inputs(m, N, rng);
        Eigen::MatrixXd g, g2, Hs;
        const double J = ocp.objective(f.model.x0, v, &g, f0, {}, load);
        const double J2 = ocp.objective(f.model.x0, v + s, &g2, f0, {}, load);
        ocp.hessian_times(s, &Hs);
        const double scale = std::abs(J) + std::abs(J2) + 1.0;
        EXPECT_NEAR(J2, J + (g.array() * s.array()).sum() + 0.5 * (s.array() * Hs.array()).sum(), 1e-9 * scale);
        EXPECT_LE((g2 - g - Hs).cwiseAbs().maxCoeff(), 1e-9 * (Hs.cwiseAbs().maxCoeff() + g.cwiseAbs().maxCoeff()));
        ASSERT_TRUE(ocp.has_explicit_form());
        Eigen::VectorXd g0, v_unc;
        ocp.gradient_at_zero(f.model.x0, &g0, f0, {}, load);
        ocp.unconstrained_minimiser(f.model.x0, &v_unc, f0, {}, load);
        Eigen::MatrixXd gz, gu;
        ocp.objective(f.model.x0, Eigen::MatrixXd::Zero(m, N), &gz, f0, {}, load);
        ocp.objective(f.model.x0, Eigen::Map<const Eigen::MatrixXd>(v_unc.data(), m, N), &gu, f0, {}, load);
        EXPECT_LE((Eigen::Map<const Eigen::VectorXd>(gz.data(), nv) - g0).cwiseAbs().maxCoeff(),
                  1e-10 * g0.cwiseAbs().maxCoeff());
        EXPECT_LE(gu.cwiseAbs().maxCoeff(), 1e-8 * g0.cwiseAbs().maxCoeff());
        // The active-set method on the explicit form and GPCG alone reach the same box solution.
        OcpSolverOptions gp;
        gp.use_explicit_form = false;
        const OcpSolution a = OcpSolver(ocp).solve(f.model.x0, {}, {}, f0, {}, load);
        const OcpSolution b = OcpSolver(ocp, gp).solve(f.model.x0, {}, {}, f0, {}, load);
        EXPECT_TRUE(a.converged && b.converged);
        EXPECT_NEAR(a.objective, b.objective, 1e-7 * (std::abs(a.objective) + 1.0));
      }
}

TEST(LoadPrediction, OffIsThePapersProblemBitForBit) {
  const auto f = test::make_shear_frame();
  std::mt19937 rng(47);
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic}) {
    OcpSpec off = load_spec(cost, StateWeight::hamiltonian(), LoadReference::kZero);
    off.load_prediction = false;
    OcpSpec on = off;
    on.load_prediction = true;
    ModalOcp a(f.model, off), b(f.model, on);
    const Eigen::MatrixXd v = random_inputs(a.n_inputs(), a.n_steps(), rng);
    Eigen::MatrixXd ga, gb;
    EXPECT_EQ(a.objective(f.model.x0, v, &ga), b.objective(f.model.x0, v, &gb));  // no load given: none
    EXPECT_EQ((ga - gb).cwiseAbs().maxCoeff(), 0.0);
    Eigen::VectorXd ua, ub;
    a.unconstrained_minimiser(f.model.x0, &ua);
    b.unconstrained_minimiser(f.model.x0, &ub);
    EXPECT_EQ((ua - ub).cwiseAbs().maxCoeff(), 0.0);
    // A load without the option is refused.
    EXPECT_THROW(a.objective(f.model.x0, v, nullptr, {}, {}, storey_load(f.model, 1e3)), std::invalid_argument);
  }
}

TEST(LoadPrediction, TheResidualRecoversALoadOfTheModel) {
  const auto f = test::make_shear_frame();
  const Eigen::VectorXd load = storey_load(f.model, 2e4);
  ModalOcp ocp(f.model, load_spec(ControlCost::kSuppliedEnergy, StateWeight::hamiltonian(), LoadReference::kZero));
  std::mt19937 rng(53);
  const Eigen::VectorXd force = f.model.u_max.asDiagonal() * random_inputs(ocp.n_inputs(), 1, rng);
  const Eigen::VectorXd x1 = ocp.simulate(f.model.x0, force, load);
  EXPECT_LE((ocp.load_residual(f.model.x0, force, x1) - load).cwiseAbs().maxCoeff(), 1e-7 * load.cwiseAbs().maxCoeff());
  // No load: the residual of an unloaded step is zero.
  const Eigen::VectorXd x1u = ocp.simulate(f.model.x0, force);
  EXPECT_LE(ocp.load_residual(f.model.x0, force, x1u).cwiseAbs().maxCoeff(), 1e-7 * load.cwiseAbs().maxCoeff());
}

// The closed loop on the prediction model itself under a constant load, from rest: the paper's prediction does
// not hold against the load (on this frame it ends near the load's own static deflection; on the paper tower it
// ratchets to 3.1x, docs/results.md); the load observer has the load exactly from the first pair of states on, and
// with it the reference-zero cost holds the structure well inside that deflection and the equilibrium reference
// settles on it.
TEST(LoadPrediction, ClosedLoopUnderAConstantLoad) {
  const auto f = test::make_shear_frame();
  const Eigen::VectorXd load = storey_load(f.model, 5e3);
  MpcConfig base;
  base.control_period_s = 0.01;
  base.horizon_steps = 30;
  base.solve_budget_s = 10.0;  // no wall-clock effect: converge every period
  ModalOcp sim(f.model, load_spec(ControlCost::kSuppliedEnergy, StateWeight::hamiltonian(), LoadReference::kZero));
  const Eigen::VectorXd xs = sim.loaded_equilibrium(load);
  const int top = f.top_dofs[0], n = f.model.n_dof();
  auto run = [&](MpcConfig cfg) {
    MpcController mpc(f.model, cfg);
    Eigen::VectorXd x = Eigen::VectorXd::Zero(f.model.n_state());
    for (int k = 0; k < 300; ++k) {
      const MpcStep st = mpc.step(x, static_cast<uint64_t>(k) * 10'000'000ull);
      x = sim.simulate(x, st.force_N, load);
      if (cfg.load_prediction && k >= 1)
        EXPECT_LE((mpc.load_estimate() - load).cwiseAbs().maxCoeff(), 1e-6 * load.cwiseAbs().maxCoeff()) << k;
    }
    return std::pair<double, uint64_t>(x[n + top], mpc.load_updates());
  };
  const double q_static = xs[n + top];
  ASSERT_GT(std::abs(q_static), 0.0);
  const auto paper = run(base);
  EXPECT_GT(paper.first / q_static, 0.9);
  MpcConfig zero = base;
  zero.load_prediction = true;
  const auto held = run(zero);
  EXPECT_EQ(held.second, 299u);
  EXPECT_LT(std::abs(held.first / q_static), 0.5);
  MpcConfig eq = zero;
  eq.load_reference = LoadReference::kLoadedEquilibrium;
  EXPECT_NEAR(run(eq).first / q_static, 1.0, 1e-3);
}

TEST(LoadPrediction, ObserverUsesOnlyPairsOnePeriodApart) {
  const auto f = test::make_shear_frame();
  MpcConfig cfg;
  cfg.control_period_s = 0.01;
  cfg.horizon_steps = 10;
  cfg.solve_budget_s = 10.0;
  cfg.load_prediction = true;
  MpcController mpc(f.model, cfg);
  const Eigen::VectorXd x = f.model.x0;
  EXPECT_EQ(mpc.load_estimate().size(), f.model.n_dof());
  mpc.step(x, 0);
  mpc.step(x, 10'000'000);  // one period: used
  EXPECT_EQ(mpc.load_updates(), 1u);
  mpc.step(x, 30'000'000);  // two periods: not used
  EXPECT_EQ(mpc.load_updates(), 1u);
  mpc.record_command(Eigen::VectorXd::Zero(f.model.n_inputs()));  // a rejected state between: not used
  mpc.step(x, 40'000'000);
  EXPECT_EQ(mpc.load_updates(), 1u);
  mpc.step(x, 50'000'000);
  EXPECT_EQ(mpc.load_updates(), 2u);
  mpc.step(x);  // no stamp: consecutive calls are consecutive periods
  EXPECT_EQ(mpc.load_updates(), 3u);
}

}  // namespace
}  // namespace hil::mpc
