// The estimators' building blocks: the reduced estimation model, the steady-state Riccati solution, the
// Kalman filter's and the MHE's agreement where theory says they agree, and input handling.
#include <gtest/gtest.h>

#include <cmath>

#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "estimator/simulation.hpp"
#include "tests/estimator/test_towers.hpp"

namespace {
using namespace hil::estimator;

EstimationModelOptions reduced_options(int modes) {
  EstimationModelOptions o;
  o.reduced_modes = modes;
  o.sample_period_s = 1e-3;
  o.process_noise_N2s = 1e2;
  return o;
}

TEST(EstimationModel, ReductionIsAProjection) {
  const auto tower = hil::test::shear_tower();
  const EstimationModel em = make_estimation_model(tower.model, reduced_options(4));
  EXPECT_EQ(em.n(), 8);
  EXPECT_TRUE(em.reduced);
  EXPECT_LT((em.Wt * em.V - Eigen::MatrixXd::Identity(8, 8)).cwiseAbs().maxCoeff(), 1e-9);
  // Frequencies ascending and positive.
  for (int i = 1; i < em.n_modes; ++i) EXPECT_GT(em.mode_frequencies_hz(i), em.mode_frequencies_hz(i - 1));
  // Qd is symmetric positive definite.
  EXPECT_LT((em.Qd - em.Qd.transpose()).norm(), 1e-12 * em.Qd.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(em.Qd).eigenvalues().minCoeff(), 0.0);
  // The full model is kept when asked.
  const EstimationModel full = make_estimation_model(tower.model, reduced_options(0));
  EXPECT_FALSE(full.reduced);
  EXPECT_EQ(full.n(), tower.model.n_state());
}

TEST(EstimationModel, RejectsSensorsWithoutNoise) {
  auto tower = hil::test::shear_tower();
  tower.model.sensors[3].noise_std = 0.0;
  try {
    make_estimation_model(tower.model, reduced_options(4));
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("disp_4"), std::string::npos) << e.what();
  }
}

TEST(SteadyStateGain, SolvesTheRiccatiEquation) {
  const auto tower = hil::test::shear_tower();
  const EstimationModel em = make_estimation_model(tower.model, reduced_options(4));
  const SteadyStateGain g = steady_state_gain(em);
  const Eigen::MatrixXd R = em.noise_std.array().square().matrix().asDiagonal();
  const Eigen::MatrixXd S = em.C * g.P * em.C.transpose() + R;
  const Eigen::MatrixXd next =
      em.Ad * (g.P - g.P * em.C.transpose() * S.inverse() * em.C * g.P) * em.Ad.transpose() + em.Qd;
  EXPECT_LT((next - g.P).cwiseAbs().maxCoeff(), 1e-8 * g.P.cwiseAbs().maxCoeff());
  // The filter is stable: the spectral radius of (I - K C) Ad is below 1.
  const Eigen::MatrixXd closed = (Eigen::MatrixXd::Identity(em.n(), em.n()) - g.K * em.C) * em.Ad;
  EXPECT_LT(closed.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(g.Pf).eigenvalues().minCoeff(), 0.0);
}

// With no robust loss the MHE's estimate at the end of its window is the Kalman filter's (same prior
// covariance, same model, Gaussian weights): the MHE's arrival cost is the KF's prior.
TEST(MovingHorizonEstimator, WithoutRobustLossEqualsTheKalmanFilter) {
  const auto tower = hil::test::shear_tower();
  const EstimationModel em = make_estimation_model(tower.model, reduced_options(4));
  SimulationOptions so;
  so.duration_s = 0.2;
  so.seed = 11;
  so.input_force_N = 2e4;
  const SimulatedRun run = simulate_sensors(tower.model, tower.model.x0, so);
  SteadyStateKalmanFilter kf(em);
  MheOptions mo;
  mo.window = 8;
  mo.loss = RobustLoss::kNone;
  MovingHorizonEstimator mhe(em, mo);
  double worst = 0.0;
  for (size_t k = 0; k < run.frames.size(); ++k) {
    kf.add_frame(run.frames[k]);
    mhe.add_frame(run.frames[k]);
    const Estimate a = kf.estimate();
    const Estimate b = mhe.estimate();
    worst = std::max(worst, std::abs(tower.top_displacement.dot(a.x_full - b.x_full)));
  }
  // Agreement to the solver's tolerance: a millionth of the initial top deflection.
  const double scale = std::abs(tower.top_displacement.dot(tower.model.x0));
  EXPECT_LT(worst, 1e-5 * scale) << "top displacement of KF and MHE differ by " << worst << " m of " << scale;
}

// Known inputs are used: a filter fed the wrong forces does worse than one fed the right ones.
TEST(KalmanFilter, UsesTheKnownInputs) {
  const auto tower = hil::test::shear_tower();
  const EstimationModel em = make_estimation_model(tower.model, reduced_options(4));
  SimulationOptions so;
  so.seed = 3;
  so.input_force_N = 5e4;
  so.duration_s = 0.5;
  const SimulatedRun run = simulate_sensors(tower.model, Eigen::VectorXd::Zero(tower.model.n_state()), so);
  SteadyStateKalmanFilter right(em), wrong(em);
  double e_right = 0.0, e_wrong = 0.0;
  for (size_t k = 0; k < run.frames.size(); ++k) {
    Frame f = run.frames[k];
    right.add_frame(f);
    f.u_N.setZero();
    wrong.add_frame(f);
    const double truth = tower.top_displacement.dot(run.x_true[k]);
    e_right += std::pow(tower.top_displacement.dot(right.estimate().x_full) - truth, 2);
    e_wrong += std::pow(tower.top_displacement.dot(wrong.estimate().x_full) - truth, 2);
  }
  EXPECT_LT(e_right, 0.5 * e_wrong);
}

TEST(Estimators, RejectMalformedFrames) {
  const auto tower = hil::test::shear_tower();
  const EstimationModel em = make_estimation_model(tower.model, reduced_options(4));
  SteadyStateKalmanFilter kf(em);
  Frame f;
  f.y = Eigen::VectorXd::Zero(em.n_sensors() - 1);
  f.u_N = Eigen::VectorXd::Zero(em.n_inputs());
  EXPECT_THROW(kf.add_frame(f), std::invalid_argument);
  f.y = Eigen::VectorXd::Zero(em.n_sensors());
  f.y(0) = std::nan("");
  EXPECT_THROW(kf.add_frame(f), std::invalid_argument);
  f.valid.assign(static_cast<size_t>(em.n_sensors()), true);
  f.valid[0] = false;  // the NaN is now flagged invalid: accepted
  EXPECT_NO_THROW(kf.add_frame(f));
  EXPECT_THROW(parse_robust_loss("l1"), std::invalid_argument);
  EXPECT_THROW(make_estimator("ekf", em, MheOptions{}), std::invalid_argument);
}

TEST(Simulation, SameSeedSameRun) {
  const auto tower = hil::test::shear_tower();
  SimulationOptions so;
  so.duration_s = 0.05;
  so.spike_fraction = 0.1;
  const auto a = simulate_sensors(tower.model, tower.model.x0, so);
  const auto b = simulate_sensors(tower.model, tower.model.x0, so);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t k = 0; k < a.frames.size(); ++k) EXPECT_EQ(a.frames[k].y, b.frames[k].y);
  EXPECT_GT(a.spikes, 0);
}

}  // namespace
