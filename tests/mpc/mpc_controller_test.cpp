// The receding-horizon controller (mpc/mpc_controller.hpp) as a library: commands always within the limits,
// warm-started closed loop removes energy, a faulty actuator leaves the problem and is commanded its measured
// force, and comes back; bad states are rejected.
#include <gtest/gtest.h>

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
  std::vector<bool> ok(static_cast<size_t>(m), true);
  ok[0] = false;
  Eigen::VectorXd measured = Eigen::VectorXd::Zero(m);
  measured(0) = 1234.5;
  mpc.set_actuator_health(ok, measured);
  const auto faulty = mpc.step(model.x0);
  EXPECT_EQ(faulty.excluded_actuators, 1);
  EXPECT_DOUBLE_EQ(faulty.force_N(0), 1234.5);  // held at the measured force
  // A measured force beyond the limit is clamped: nothing out of limits is ever commanded.
  measured(0) = 10 * model.u_max(0);
  mpc.set_actuator_health(ok, measured);
  EXPECT_DOUBLE_EQ(mpc.step(model.x0).force_N(0), model.u_max(0));
  // The others compensate: the plan differs from the healthy one.
  EXPECT_GT((faulty.force_N.tail(m - 1) - healthy.force_N.tail(m - 1)).norm(), 1.0);
  mpc.set_actuator_health(std::vector<bool>(static_cast<size_t>(m), true), measured);
  const auto back = mpc.step(model.x0);
  EXPECT_EQ(back.excluded_actuators, 0);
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

}  // namespace
