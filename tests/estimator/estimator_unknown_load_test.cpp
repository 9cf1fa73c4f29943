// The unknown-load states (EstimationModelOptions::unknown_load, docs/estimator.md "Unknown loads"): a constant
// unknown load is recovered from simulated sensors (modal forces on a reduced model, the ground acceleration on
// the full one), the state estimate is better for it, and with the option off the model and the estimates are
// exactly those without it.
#include <gtest/gtest.h>

#include <cmath>

#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "estimator/simulation.hpp"
#include "tests/estimator/test_towers.hpp"

namespace {
using namespace hil::estimator;
using Kind = EstimationModelOptions::UnknownLoad::Kind;

EstimationModelOptions options(int modes, Kind kind) {
  EstimationModelOptions o;
  o.reduced_modes = modes;
  o.sample_period_s = 1e-3;
  o.process_noise_N2s = 1e2;
  o.unknown_load = unknown_load_defaults(kind);
  return o;
}

// The shear tower with DOF labels (every storey's ux), which the ground pattern needs.
hil::model::PhModel labelled_tower() {
  auto m = hil::test::shear_tower().model;
  for (int i = 0; i < m.n_dof(); ++i) m.dofs.push_back({i, 0});
  return m;
}

struct LoadRun {
  Eigen::VectorXd mean_load;   // the load estimate averaged over the last 0.5 s
  double rms_error_m = 0.0;    // RMS over DOFs and estimates (from 0.5 s) of the displacement error
};

LoadRun estimate(const hil::model::PhModel& m, const EstimationModelOptions& o, const SimulatedRun& run,
             const std::string& method) {
  MheOptions mo;
  auto est = make_estimator(method, make_estimation_model(m, o), mo);
  LoadRun r;
  int loads = 0, count = 0;
  double sq = 0.0;
  const double end = run.t_s.back();
  for (size_t k = 0; k < run.frames.size(); ++k) {
    est->add_frame(run.frames[k]);
    if (k % 10 != 0) continue;
    const Estimate e = est->estimate();
    if (run.t_s[k] < 0.5) continue;
    sq += (e.x_full - run.x_true[k]).tail(m.n_dof()).squaredNorm() / m.n_dof();
    ++count;
    if (run.t_s[k] >= end - 0.5 && e.loads.size()) {
      r.mean_load = loads ? Eigen::VectorXd(r.mean_load + e.loads) : e.loads;
      ++loads;
    }
  }
  if (loads) r.mean_load /= loads;
  r.rms_error_m = std::sqrt(sq / count);
  return r;
}

// Two modal forces held from t = 0 on the tower at rest, 3 of 6 modes kept: both estimators recover them to
// 2 % and their displacement error is far below the one without the load states.
TEST(UnknownLoad, ConstantModalForcesAreRecovered) {
  const auto m = hil::test::shear_tower().model;
  const EstimationModelOptions o = options(3, Kind::kModes);
  const EstimationModel em = make_estimation_model(m, o);
  ASSERT_EQ(em.n_loads, 2);
  EXPECT_EQ(em.n(), 8);
  const Eigen::Vector2d d0(3e4, -1e4);
  SimulationOptions so;
  so.seed = 11;
  so.duration_s = 3.0;
  const Eigen::VectorXd f = em.load_patterns * d0;
  so.external_force_N = [&](double) { return f; };
  const SimulatedRun run = simulate_sensors(m, Eigen::VectorXd::Zero(m.n_state()), so);
  for (const std::string method : {"kf", "mhe"}) {
    const LoadRun with = estimate(m, o, run, method);
    const LoadRun without = estimate(m, options(3, Kind::kNone), run, method);
    ASSERT_EQ(with.mean_load.size(), 2) << method;
    EXPECT_LT((with.mean_load - d0).norm(), 0.02 * d0.norm()) << method << ": " << with.mean_load.transpose();
    EXPECT_LT(with.rms_error_m, 0.2 * without.rms_error_m) << method << ": " << with.rms_error_m << " vs "
                                                           << without.rms_error_m;
  }
}

// A constant ground acceleration of 0.5 m/s^2 (f = -M r a_g) on the full model (no truncated modes to miss
// its static share): recovered to 2 %.
TEST(UnknownLoad, ConstantGroundAccelerationIsRecovered) {
  const auto m = labelled_tower();
  EstimationModelOptions o = options(0, Kind::kGround);
  o.unknown_load.rate_psd = 1.0;  // (m/s^2)^2/s: a slowly varying load (the default is for earthquake motion)
  const EstimationModel em = make_estimation_model(m, o);
  ASSERT_EQ(em.n_loads, 1);
  EXPECT_EQ(em.n(), m.n_state() + 1);
  const double a_g = 0.5;
  SimulationOptions so;
  so.seed = 12;
  so.duration_s = 3.0;
  const Eigen::VectorXd f = em.load_patterns.col(0) * a_g;
  EXPECT_NEAR(f.sum(), -m.M.sum() * a_g, 1e-9 * m.M.sum());
  so.external_force_N = [&](double) { return f; };
  const SimulatedRun run = simulate_sensors(m, Eigen::VectorXd::Zero(m.n_state()), so);
  for (const std::string method : {"kf", "mhe"}) {
    const LoadRun with = estimate(m, o, run, method);
    ASSERT_EQ(with.mean_load.size(), 1) << method;
    EXPECT_NEAR(with.mean_load(0), a_g, 0.02 * a_g) << method;
  }
}

// The augmented model: the loads are no part of the full state, get unit process noise after balancing, and
// enter the dynamics through their pattern, mode i's force on mode i alone; without a robust loss the MHE still equals the Kalman filter.
TEST(UnknownLoad, AugmentedModelStructureAndMheEqualsKalman) {
  const auto m = hil::test::shear_tower().model;
  const EstimationModel em = make_estimation_model(m, options(3, Kind::kModes));
  const int n = em.n() - em.n_loads;
  // Modal forces have no static share beyond the kept modes (M-orthogonality): V's load columns vanish.
  EXPECT_LT(em.V.rightCols(em.n_loads).cwiseAbs().maxCoeff(), 1e-12 * em.V.leftCols(n).cwiseAbs().maxCoeff());
  EXPECT_EQ(em.Wt.bottomRows(em.n_loads).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(em.Qd.bottomRightCorner(em.n_loads, em.n_loads).isIdentity());
  EXPECT_TRUE(em.Ad.bottomRightCorner(em.n_loads, em.n_loads).isIdentity());  // random walk
  EXPECT_GT(em.Ad.topRightCorner(n, em.n_loads).cwiseAbs().maxCoeff(), 0.0);
  // Mode i's force reaches mode i only: the pattern M phi_i is orthogonal to the other modes.
  // Mode i's force reaches mode i's momentum only (the pattern M phi_i is M-orthogonal to the other modes).
  const Eigen::MatrixXd input = em.A.topRightCorner(n, em.n_loads);
  for (int i = 0; i < em.n_loads; ++i) {
    Eigen::VectorXd others = input.col(i);
    others(i) = 0.0;
    EXPECT_LT(others.cwiseAbs().maxCoeff(), 1e-9 * std::abs(input(i, i))) << i;
  }
  const SteadyStateGain g = steady_state_gain(em);
  EXPECT_LT(g.riccati_residual, 1e-8);
  SimulationOptions so;
  so.seed = 13;
  so.duration_s = 0.3;
  so.input_force_N = 2e4;
  const SimulatedRun run = simulate_sensors(m, m.x0, so);
  MheOptions mo;
  mo.loss = RobustLoss::kNone;
  MovingHorizonEstimator mhe(em, mo);
  SteadyStateKalmanFilter kf(em);
  double worst = 0.0, scale = 0.0;
  for (size_t k = 0; k < run.frames.size(); ++k) {
    mhe.add_frame(run.frames[k]);
    kf.add_frame(run.frames[k]);
    if (k % 10 != 0) continue;
    const Estimate a = mhe.estimate(), b = kf.estimate();
    worst = std::max(worst, (a.x_full - b.x_full).cwiseAbs().maxCoeff());
    scale = std::max(scale, b.x_full.cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-5 * scale);
  // A Gauss-Markov load decays in the model.
  EstimationModelOptions gm = options(3, Kind::kModes);
  gm.unknown_load.time_constant_s = 0.5;
  const EstimationModel em_gm = make_estimation_model(m, gm);
  EXPECT_NEAR(em_gm.Ad(em_gm.n() - 1, em_gm.n() - 1), std::exp(-1e-3 / 0.5), 1e-15);
}

// With the option off (whatever its other fields say) the model and every estimate are bit for bit those of the
// default options.
TEST(UnknownLoad, OffIsBitForBitTheModelWithout) {
  const auto m = hil::test::shear_tower().model;
  EstimationModelOptions plain;
  plain.reduced_modes = 3;
  EstimationModelOptions off = plain;
  off.unknown_load.kind = Kind::kNone;
  off.unknown_load.count = 3;
  off.unknown_load.rate_psd = 5.0;
  off.unknown_load.time_constant_s = 1.0;
  const EstimationModel a = make_estimation_model(m, plain), b = make_estimation_model(m, off);
  EXPECT_EQ(b.n_loads, 0);
  EXPECT_TRUE(a.Ad == b.Ad && a.Bd == b.Bd && a.C == b.C && a.Qd == b.Qd && a.P0 == b.P0 && a.V == b.V &&
              a.Wt == b.Wt && a.state_scale == b.state_scale);
  SimulationOptions so;
  so.seed = 14;
  so.duration_s = 0.2;
  so.input_force_N = 2e4;
  so.spike_fraction = 0.02;
  const SimulatedRun run = simulate_sensors(m, m.x0, so);
  for (const std::string method : {"kf", "mhe"}) {
    auto ea = make_estimator(method, a, MheOptions{});
    auto eb = make_estimator(method, b, MheOptions{});
    for (size_t k = 0; k < run.frames.size(); ++k) {
      ea->add_frame(run.frames[k]);
      eb->add_frame(run.frames[k]);
      if (k % 10 != 0) continue;
      const Estimate x = ea->estimate(), y = eb->estimate();
      ASSERT_TRUE(x.x_full == y.x_full) << method << " frame " << k;
      EXPECT_EQ(y.loads.size(), 0);
    }
  }
}

TEST(UnknownLoad, RejectsBadOptions) {
  const auto m = hil::test::shear_tower().model;
  EstimationModelOptions o = options(3, Kind::kModes);
  o.unknown_load.count = 4;  // more than the kept modes
  EXPECT_THROW(make_estimation_model(m, o), std::invalid_argument);
  o = options(3, Kind::kGround);  // no DOF labels
  EXPECT_THROW(make_estimation_model(m, o), std::invalid_argument);
  o = options(3, Kind::kModes);
  o.unknown_load.rate_psd = 0.0;
  EXPECT_THROW(make_estimation_model(m, o), std::invalid_argument);
  EXPECT_EQ(parse_unknown_load("ground"), Kind::kGround);
  EXPECT_THROW(parse_unknown_load("wind"), std::invalid_argument);
}

}  // namespace
