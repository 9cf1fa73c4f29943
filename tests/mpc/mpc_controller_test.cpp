// The receding-horizon controller (mpc/mpc_controller.hpp) as a library: commands always within the limits,
// warm-started closed loop removes energy, a faulty actuator leaves the problem and is commanded its measured
// force, and comes back; bad states are rejected.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "mpc/mpc_controller.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace {
using hil::mpc::MpcConfig;
using hil::mpc::MpcController;

MpcConfig config() {
  MpcConfig c;
  c.control_period_s = 0.01;
  c.horizon_steps = 20;
  c.solve_budget_s = 10.0;  // generous: the test checks behaviour, not speed
  return c;
}

// Actuator 0 faulty, its measured force measured_N (the others healthy at 0 N).
void fault_first(MpcController& mpc, int m, double measured_N) {
  std::vector<bool> ok(static_cast<size_t>(m), true);
  ok[0] = false;
  Eigen::VectorXd measured = Eigen::VectorXd::Zero(m);
  measured(0) = measured_N;
  mpc.set_actuator_health(ok, measured);
}

TEST(MpcController, ClosedLoopWithdrawsEnergyWithinLimits) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  MpcController mpc(model, config());
  const auto plant = hil::model::discretise_midpoint(model, 0.01);
  Eigen::VectorXd x = model.x0;
  double withdrawn = 0.0;
  for (int k = 0; k < 50; ++k) {
    const auto step = mpc.step(x);
    ASSERT_TRUE(step.force_N.allFinite());
    for (int i = 0; i < model.n_inputs(); ++i) ASSERT_LE(std::abs(step.force_N(i)), model.u_max(i));
    const Eigen::VectorXd x1 = plant.step(x, step.force_N);
    withdrawn -= hil::model::midpoint_step_energy(model, 0.01, x, x1, step.force_N).supplied_J;
    x = x1;
  }
  EXPECT_GT(withdrawn, 0.1 * hil::model::hamiltonian(model, model.x0));
  EXPECT_LT(hil::model::hamiltonian(model, x), 1e-3 * hil::model::hamiltonian(model, model.x0));
}

TEST(MpcController, FaultyActuatorLeavesTheProblemAndComesBack) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  MpcController mpc(model, config());
  const int m = model.n_inputs();
  const auto healthy = mpc.step(model.x0);
  ASSERT_EQ(healthy.excluded_actuators, 0);
  fault_first(mpc, m, 1234.5);
  const auto faulty = mpc.step(model.x0);
  EXPECT_EQ(faulty.excluded_actuators, 1);
  EXPECT_DOUBLE_EQ(faulty.force_N(0), 1234.5);  // held at the measured force
  // A measured force beyond the limit is clamped: nothing out of limits is ever commanded.
  fault_first(mpc, m, 10 * model.u_max(0));
  EXPECT_DOUBLE_EQ(mpc.step(model.x0).force_N(0), model.u_max(0));
  // The others compensate: the plan differs from the healthy one.
  EXPECT_GT((faulty.force_N.tail(m - 1) - healthy.force_N.tail(m - 1)).norm(), 1.0);
  mpc.set_actuator_health(std::vector<bool>(static_cast<size_t>(m), true), Eigen::VectorXd::Zero(m));
  const auto back = mpc.step(model.x0);
  EXPECT_EQ(back.excluded_actuators, 0);
}

// Packetized predictive control (docs/mpc.md, "Planned inputs"): the step's plan is the solution's next inputs.
TEST(MpcController, PlannedInputsAreTheSolutionsNextInputs) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  MpcConfig c = config();
  c.plan_rows = 3;
  MpcController mpc(model, c);
  const int m = model.n_inputs();
  const auto step = mpc.step(model.x0);
  ASSERT_EQ(step.plan_N.rows(), m);
  ASSERT_EQ(step.plan_N.cols(), 3);
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < m; ++i)
      EXPECT_DOUBLE_EQ(step.plan_N(i, j), std::clamp(step.solution.v(i, j + 1) * model.u_max(i), -model.u_max(i),
                                                      model.u_max(i)));
  EXPECT_GT(step.plan_N.cwiseAbs().maxCoeff(), 1.0);
  // A faulty actuator's planned inputs are its measured force, like its command.
  fault_first(mpc, m, 1234.5);
  const auto faulty = mpc.step(model.x0);
  for (int j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(faulty.plan_N(0, j), 1234.5);
  // No more rows than the horizon has beyond the first input.
  c.plan_rows = c.horizon_steps;
  EXPECT_THROW(MpcController(model, c), std::invalid_argument);
  c.plan_rows = 0;
  EXPECT_EQ(MpcController(model, c).step(model.x0).plan_N.cols(), 0);
}

TEST(MpcController, RejectsAStateOfTheWrongLength) {
  const auto frame = hil::mpc::test::make_shear_frame();
  MpcController mpc(frame.model, config());
  EXPECT_THROW(mpc.step(Eigen::VectorXd::Zero(frame.model.n_state() + 1)), std::invalid_argument);
}

TEST(MpcController, IterationBudgetStillGivesAnAdmissibleCommand) {
  const auto frame = hil::mpc::test::make_shear_frame();
  MpcConfig c = config();
  c.solver.max_iterations = 1;  // far too few to converge from a cold start
  c.solver.kkt_tol_rel = 1e-14;
  MpcController mpc(frame.model, c);
  const auto step = mpc.step(frame.model.x0);
  EXPECT_FALSE(step.solution.converged);
  EXPECT_TRUE(step.budget_exhausted);
  for (int i = 0; i < frame.model.n_inputs(); ++i) EXPECT_LE(std::abs(step.force_N(i)), frame.model.u_max(i));
}

// Cylinder lag and command delay (mpc/mpc_controller.hpp): a plant whose cylinders lag (tau) and whose commands
// act d periods late, the measured force after each command fed back as actuators/state would be.
struct LagPlantRun {
  double withdrawn = 0.0, max_force_ratio = 0.0;
};
LagPlantRun run_lag_plant(const hil::model::PhModel& model, MpcController& mpc, double tau, int d, int steps) {
  const double h = mpc.config().control_period_s, a = std::exp(-h / tau);
  const auto plant = hil::model::discretise_midpoint(model, h);
  Eigen::VectorXd x = model.x0, f = Eigen::VectorXd::Zero(model.n_inputs());
  std::vector<Eigen::VectorXd> after;
  LagPlantRun r;
  for (int k = 0; k < steps; ++k) {
    const auto step = mpc.step(x);
    f = a * f + (1.0 - a) * step.force_N;
    after.push_back(f);
    mpc.set_measured_force(static_cast<uint64_t>(k), f);
    const Eigen::VectorXd acting =
        k >= d ? after[static_cast<size_t>(k - d)] : Eigen::VectorXd::Zero(model.n_inputs()).eval();
    r.max_force_ratio = std::max(r.max_force_ratio, acting.cwiseQuotient(model.u_max).cwiseAbs().maxCoeff());
    const Eigen::VectorXd x1 = plant.step(x, acting);
    r.withdrawn -= hil::model::midpoint_step_energy(model, h, x, x1, acting).supplied_J;
    x = x1;
  }
  return r;
}

TEST(MpcControllerLag, PredictingLagAndDelayWithdrawsMore) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  const double tau = 0.03;
  for (int d : {0, 1}) {
    MpcConfig aware = config();
    aware.actuator_time_constants_s.assign(static_cast<size_t>(model.n_inputs()), tau);
    aware.command_delay_periods = d;
    MpcController ideal_mpc(model, config()), aware_mpc(model, aware);
    EXPECT_FALSE(ideal_mpc.augmented());
    EXPECT_TRUE(aware_mpc.augmented());
    const auto ideal = run_lag_plant(model, ideal_mpc, tau, d, 40);
    const auto lagged = run_lag_plant(model, aware_mpc, tau, d, 40);
    EXPECT_GT(lagged.withdrawn, ideal.withdrawn * 1.02) << "delay " << d;
    EXPECT_LE(lagged.max_force_ratio, 1.0 + 1e-12);
    EXPECT_EQ(aware_mpc.commands_sent(), 40u);
  }
}

TEST(MpcControllerLag, MeasuredForceIsTheInitialForceAndIdealIgnoresIt) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  const int m = model.n_inputs();
  MpcConfig aware = config();
  aware.actuator_time_constants_s.assign(static_cast<size_t>(m), 0.03);
  // The same first command; then a measurement of +u_max or -u_max after it changes the next command.
  MpcController up(model, aware), down(model, aware);
  const auto first = up.step(model.x0);
  EXPECT_EQ((down.step(model.x0).force_N - first.force_N).cwiseAbs().maxCoeff(), 0.0);
  up.set_measured_force(0, model.u_max);
  down.set_measured_force(0, -model.u_max);
  up.set_measured_force(5, Eigen::VectorXd::Zero(m));  // not sent yet: ignored
  EXPECT_GT((up.step(model.x0).force_N - down.step(model.x0).force_N).norm(), 1.0);
  EXPECT_THROW(up.set_measured_force(0, Eigen::VectorXd::Zero(m + 1)), std::invalid_argument);
  // Ideal actuators: measurements and recorded commands change nothing (the paper's problem).
  MpcController a(model, config()), b(model, config());
  for (int k = 0; k < 3; ++k) {
    const auto sa = a.step(model.x0);
    b.set_measured_force(static_cast<uint64_t>(k), model.u_max);
    const auto sb = b.step(model.x0);
    EXPECT_EQ((sa.force_N - sb.force_N).cwiseAbs().maxCoeff(), 0.0);
  }
  b.record_command(Eigen::VectorXd::Zero(m));
  EXPECT_EQ(b.commands_sent(), 4u);
}

// Reduced prediction model (mpc/mpc_controller.hpp, docs/mpc.md "Reduced prediction model").
struct LoopRun {
  std::vector<Eigen::VectorXd> forces;
  double withdrawn = 0.0;
};
LoopRun run_loop(const hil::model::PhModel& model, MpcController& mpc, int steps) {
  const double h = mpc.config().control_period_s;
  const auto plant = hil::model::discretise_midpoint(model, h);  // the full plant
  Eigen::VectorXd x = model.x0;
  LoopRun r;
  for (int k = 0; k < steps; ++k) {
    const auto step = mpc.step(x);
    r.forces.push_back(step.force_N);
    const Eigen::VectorXd x1 = plant.step(x, step.force_N);
    r.withdrawn -= hil::model::midpoint_step_energy(model, h, x, x1, step.force_N).supplied_J;
    x = x1;
  }
  return r;
}

TEST(MpcControllerReduced, AllModesReproduceTheFullPrediction) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  const int m = model.n_inputs();
  for (int variant = 0; variant < 3; ++variant) {
    MpcConfig full = config();
    full.solver.kkt_tol_rel = 1e-11;
    if (variant == 1) full.weight = hil::mpc::StateWeight::dof_subset(frame.top_dofs);
    if (variant == 2) {  // the augmented prediction: lag and delay go through the same projection
      full.actuator_time_constants_s.assign(static_cast<size_t>(m), 0.02);
      full.command_delay_periods = 1;
    }
    MpcConfig all = full;
    all.prediction_modes = model.n_dof();
    MpcController a(model, full), b(model, all);
    EXPECT_FALSE(a.reduced());
    ASSERT_TRUE(b.reduced());
    EXPECT_EQ(b.n_prediction_state(), model.n_state());
    EXPECT_EQ(b.prediction_static_shapes(), 0);  // nothing truncated: no static correction
    // The same first plan (the same OCP in other coordinates) ...
    const auto sa = a.step(model.x0), sb = b.step(model.x0);
    EXPECT_NEAR(sa.solution.objective, sb.solution.objective, 1e-8 * std::abs(sa.solution.objective)) << variant;
    EXPECT_LT((sa.solution.u_N - sb.solution.u_N).cwiseAbs().maxCoeff(), 1e-6 * model.u_max.maxCoeff()) << variant;
    // ... and the same closed loop.
    MpcController a2(model, full), b2(model, all);
    const auto ra = run_loop(model, a2, 20), rb = run_loop(model, b2, 20);
    for (size_t k = 0; k < ra.forces.size(); ++k)
      ASSERT_LT((ra.forces[k] - rb.forces[k]).cwiseAbs().maxCoeff(), 1e-5 * model.u_max.maxCoeff())
          << "variant " << variant << " step " << k;
    EXPECT_NEAR(ra.withdrawn, rb.withdrawn, 1e-6 * std::abs(ra.withdrawn));
  }
}

TEST(MpcControllerReduced, ProjectionOfAModalStateIsExact) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  for (bool static_correction : {false, true}) {
    MpcConfig c = config();
    c.prediction_modes = 3;
    c.prediction_static_correction = static_correction;
    MpcController mpc(model, c);
    ASSERT_TRUE(mpc.reduced());
    EXPECT_EQ(mpc.prediction_eigenmodes(), 3);
    const int nr = mpc.n_prediction_state();
    EXPECT_EQ(nr, 2 * (3 + mpc.prediction_static_shapes()));
    if (static_correction) EXPECT_GT(mpc.prediction_static_shapes(), 0);
    const Eigen::MatrixXd V = mpc.prediction_basis();
    ASSERT_EQ(V.rows(), model.n_state());
    ASSERT_EQ(V.cols(), nr);
    // A state in the kept shapes' span projects back to its coordinates, exactly (W^T V = I) ...
    const Eigen::VectorXd z = Eigen::VectorXd::LinSpaced(nr, -1.0, 2.0).array().sin().matrix() * 1e-3;
    const Eigen::VectorXd x = V * z;
    EXPECT_LT((mpc.prediction_state(x) - z).cwiseAbs().maxCoeff(), 1e-12 * z.cwiseAbs().maxCoeff() * 1e3);
    // ... with the same energy (H_r(z) = H(V z)).
    const double H = hil::model::hamiltonian(model, x);
    EXPECT_NEAR(hil::model::hamiltonian(mpc.prediction_model(), z), H, 1e-10 * H);
    // The static correction represents the initial (design load) state exactly.
    if (static_correction) {
      const Eigen::VectorXd back = V * mpc.prediction_state(model.x0);
      EXPECT_LT((back - model.x0).norm(), 1e-9 * model.x0.norm());
    }
    EXPECT_THROW(mpc.prediction_state(Eigen::VectorXd::Zero(model.n_state() - 1)), std::invalid_argument);
  }
  MpcConfig bad = config();
  bad.prediction_modes = -1;
  EXPECT_THROW(MpcController(model, bad), std::invalid_argument);
}

TEST(MpcControllerReduced, ReducedModelIsPortHamiltonianAndPassive) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  MpcConfig c = config();
  c.prediction_modes = 4;
  MpcController mpc(model, c);
  const auto& r = mpc.prediction_model();
  const int n = r.n_state();
  ASSERT_EQ(r.J.rows(), n);
  EXPECT_LT((r.J + r.J.transpose()).cwiseAbs().maxCoeff(), 1e-14);  // J skew
  EXPECT_LT((r.R - r.R.transpose()).cwiseAbs().maxCoeff(), 1e-12 * r.R.cwiseAbs().maxCoeff());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eR(0.5 * (r.R + r.R.transpose()));
  EXPECT_GE(eR.eigenvalues().minCoeff(), -1e-12 * eR.eigenvalues().cwiseAbs().maxCoeff());  // R psd
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eQ(0.5 * (r.Q + r.Q.transpose()));
  EXPECT_GT(eQ.eigenvalues().minCoeff(), 0.0);  // Q positive definite: H_r a storage function
  // The collocated output: y_r = B_r^T Q_r x_r is F_u^T q' of the lifted state.
  const Eigen::MatrixXd V = mpc.prediction_basis();
  const Eigen::VectorXd z = Eigen::VectorXd::LinSpaced(n, 0.5, -1.5) * 1e-3;
  EXPECT_LT((hil::model::output(r, z) - hil::model::output(model, V * z)).cwiseAbs().maxCoeff(),
            1e-10 * hil::model::output(model, V * z).cwiseAbs().maxCoeff());
  // Passive: with u = 0 the energy never grows; the discrete balance dH = h (u^T y - |R^1/2 Q x|^2) holds.
  const auto d = hil::model::discretise_midpoint(r, 0.01);
  Eigen::VectorXd x = mpc.prediction_state(model.x0);
  const Eigen::VectorXd u = 0.3 * model.u_max;
  for (int k = 0; k < 50; ++k) {
    const Eigen::VectorXd x0 = x, free = d.step(x0, Eigen::VectorXd::Zero(model.n_inputs()));
    EXPECT_LE(hil::model::hamiltonian(r, free), hil::model::hamiltonian(r, x0) * (1.0 + 1e-12));
    x = d.step(x0, u);
    const auto e = hil::model::midpoint_step_energy(r, 0.01, x0, x, u);
    const double dH = hil::model::hamiltonian(r, x) - hil::model::hamiltonian(r, x0);
    EXPECT_NEAR(dH, e.supplied_J - e.dissipated_J, 1e-9 * std::max(1.0, hil::model::hamiltonian(r, x0)));
    EXPECT_GE(e.dissipated_J, 0.0);
  }
}

TEST(MpcControllerReduced, ClosedLoopOnTheFullPlantWithdrawsNearlyAsMuch) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  MpcController full(model, config());
  MpcConfig c = config();
  c.prediction_modes = 4;
  MpcController reduced(model, c);
  const auto rf = run_loop(model, full, 50), rr = run_loop(model, reduced, 50);
  for (const auto& f : rr.forces)
    for (int i = 0; i < model.n_inputs(); ++i) ASSERT_LE(std::abs(f(i)), model.u_max(i));
  EXPECT_GT(rr.withdrawn, 0.9 * rf.withdrawn);
}

TEST(MpcControllerReduced, ExplicitFormLimitIsTheConfigs) {
  const auto frame = hil::mpc::test::make_shear_frame();
  const auto& model = frame.model;
  MpcConfig c = config();  // m N = 12 x 20 = 240: explicit by default
  c.prediction_modes = 4;
  c.solver.kkt_tol_rel = 1e-11;
  MpcController with(model, c);
  EXPECT_TRUE(with.ocp().has_explicit_form());
  c.explicit_max_variables = 0;
  MpcController without(model, c);
  EXPECT_FALSE(without.ocp().has_explicit_form());
  const auto a = with.step(model.x0), b = without.step(model.x0);
  EXPECT_LT((a.force_N - b.force_N).cwiseAbs().maxCoeff(), 1e-5 * model.u_max.maxCoeff());
  c.explicit_max_variables = -1;
  EXPECT_THROW(MpcController(model, c), std::invalid_argument);
}

}  // namespace
