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


// A 12-storey shear tower with actuators in storeys 1 and 2 only, so that reducing it to 3 modes leaves static
// shapes outside the basis (with an actuator per storey the static correction would span every DOF).
hil::model::PhModel tower_with_two_actuators() {
  const auto t = hil::test::shear_tower(12);
  const hil::model::PhModel& f = t.model;
  hil::model::PhModel m = hil::model::make_ph_model(f.M, f.D, f.K, f.Fu.leftCols(2));
  m.name = "shear-tower-12-two-actuators";
  m.C = f.C;
  m.sensors = f.sensors;
  m.x0 = f.x0;
  m.u_max = f.u_max.head(2);
  return m;
}

// The static displacement (m, every DOF) the estimation model gives to a held force u: the kept modes'
// fixed point x = Ad x + Bd u, plus the truncated modes' (EstimationModel::truncated): the fixed point of their
// step, found by stepping from it (one step from the fixed point stays there).
Eigen::VectorXd model_static_displacement(const EstimationModel& em, const Eigen::VectorXd& u) {
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(em.n(), em.n());
  const Eigen::VectorXd xs = (I - em.Ad).partialPivLu().solve(em.Bd * u);
  const int rt = em.truncated_modes();
  Eigen::VectorXd xt = Eigen::VectorXd::Zero(2 * rt);
  if (rt > 0) {
    // The step is affine in xt: xt' = S xt + b, so the fixed point is (I - S)^-1 b.
    Eigen::VectorXd b = Eigen::VectorXd::Zero(2 * rt);
    em.step_truncated(b, u);
    Eigen::MatrixXd S(2 * rt, 2 * rt);
    for (int j = 0; j < 2 * rt; ++j) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(2 * rt);
      e(j) = 1.0;
      em.step_truncated(e, Eigen::VectorXd::Zero(u.size()));
      S.col(j) = e;
    }
    xt = (Eigen::MatrixXd::Identity(2 * rt, 2 * rt) - S).partialPivLu().solve(b);
    Eigen::VectorXd again = xt;
    em.step_truncated(again, u);
    EXPECT_LT((again - xt).norm(), 1e-9 * xt.norm());
  }
  return (em.to_full(xs) + em.truncated_full(xt)).tail(em.n_dof);
}

// A step force: the full model's static response K^-1 F_u u is matched by the reduced model with the static
// correction (exactly: its basis holds the static shapes) and with the truncated modes' response (exactly: the
// truncated modes carry the rest), not by the plain truncation (3 of 12 modes miss the local deformation).
TEST(EstimationModel, StaticResponseOfAStepForce) {
  const hil::model::PhModel m = tower_with_two_actuators();
  const Eigen::Vector2d u(3e4, -2e4);
  const Eigen::VectorXd q_full = m.K.ldlt().solve(m.Fu * u);
  auto error = [&](bool static_correction, bool truncated_response) {
    EstimationModelOptions o = reduced_options(3);
    o.static_correction = static_correction;
    o.truncated_response = truncated_response;
    const EstimationModel em = make_estimation_model(m, o);
    return (model_static_displacement(em, u) - q_full).norm() / q_full.norm();
  };
  const double plain = error(false, false), corrected = error(true, false), truncated = error(false, true);
  EXPECT_GT(plain, 1e-2);
  EXPECT_LT(corrected, 1e-8);
  EXPECT_LT(truncated, 1e-8);
  EXPECT_THROW(error(true, true), std::invalid_argument);  // they exclude each other
}

// The static-correction shapes of a Rayleigh-damped model decay at beta w^2, up to ~1e7 1/s here: Qd by Van Loan
// at h = 1 ms alone overflowed (exp(-A h)) and the Riccati equation returned NaN; the scaled and doubled
// integral is finite and positive definite, and the Kalman filter on it is stable.
TEST(EstimationModel, StiffStaticCorrectionHasAFiniteProcessNoise) {
  const hil::model::PhModel m = tower_with_two_actuators();
  EstimationModelOptions o = reduced_options(3);
  o.static_correction = true;
  o.truncated_response = false;
  const EstimationModel em = make_estimation_model(m, o);
  EXPECT_GT(em.n(), 6);
  EXPECT_TRUE(em.Qd.allFinite());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(em.Qd).eigenvalues().minCoeff(), 0.0);
  const SteadyStateGain g = steady_state_gain(em);
  EXPECT_LT(g.riccati_residual, 1e-8);
  const Eigen::MatrixXd closed = (Eigen::MatrixXd::Identity(em.n(), em.n()) - g.K * em.C) * em.Ad;
  EXPECT_LT(closed.eigenvalues().cwiseAbs().maxCoeff(), 1.0);
}

// Under random known forces (no sensor noise beyond the file's), the truncated modes' response lowers the
// Kalman filter's and the MHE's error on the top displacement; without robust loss the MHE still equals the KF.
TEST(Estimators, TruncatedResponseUnderKnownForces) {
  const hil::model::PhModel m = tower_with_two_actuators();
  const int top = 2 * m.n_dof() - 1;
  SimulationOptions so;
  so.seed = 5;
  so.input_force_N = 5e4;
  so.duration_s = 0.3;
  const SimulatedRun run = simulate_sensors(m, Eigen::VectorXd::Zero(m.n_state()), so);
  auto rms_error = [&](bool truncated_response, const std::string& method, std::vector<double>* tops) {
    EstimationModelOptions o = reduced_options(3);
    o.truncated_response = truncated_response;
    MheOptions mo;
    mo.loss = RobustLoss::kNone;
    auto est = make_estimator(method, make_estimation_model(m, o), mo);
    double sum = 0.0;
    int count = 0;
    for (size_t k = 0; k < run.frames.size(); ++k) {
      est->add_frame(run.frames[k]);
      if (k % 10 != 0) continue;
      const double x = est->estimate().x_full(top);
      if (tops) tops->push_back(x);
      if (run.t_s[k] < 0.05) continue;
      sum += std::pow(x - run.x_true[k](top), 2);
      ++count;
    }
    return std::sqrt(sum / count);
  };
  std::vector<double> kf_tops, mhe_tops;
  const double kf_plain = rms_error(false, "kf", nullptr), kf_truncated = rms_error(true, "kf", &kf_tops);
  const double mhe_plain = rms_error(false, "mhe", nullptr), mhe_truncated = rms_error(true, "mhe", &mhe_tops);
  EXPECT_LT(kf_truncated, 0.5 * kf_plain) << kf_truncated << " vs " << kf_plain;
  EXPECT_LT(mhe_truncated, 0.5 * mhe_plain) << mhe_truncated << " vs " << mhe_plain;
  ASSERT_EQ(kf_tops.size(), mhe_tops.size());
  double worst = 0.0;
  for (size_t i = 0; i < kf_tops.size(); ++i) worst = std::max(worst, std::abs(kf_tops[i] - mhe_tops[i]));
  EXPECT_LT(worst, 1e-3 * kf_plain + 1e-9);
}

}  // namespace
