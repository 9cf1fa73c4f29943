// The receding-horizon controller (mpc/mpc_controller.hpp) as a library: commands always within the limits,
// warm-started closed loop removes energy, a faulty actuator leaves the problem and is commanded its measured
// force, and comes back; bad states are rejected.
#include <gtest/gtest.h>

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

}  // namespace
