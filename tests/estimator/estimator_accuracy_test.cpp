// The estimators on the paper's tower (deploy/buildings/paper-6storey.toml, 304 states, 72 sensors) in the
// paper's scenario: the wind deflection x0, then free decay, sensors simulated at 1 kHz with seeded noise;
// estimates at the 100 Hz control rate from the undeflected guess x = 0 (the first three without the first-frame
// estimate, the start they were written for). Checks the figures:
//  - Gaussian noise: the MHE's RMS error of the top-storey displacement is within 10 % of the KF's (or better);
//  - 2 % of the readings replaced by 50-sigma spikes: the MHE's RMS error is at most half the KF's;
//  - both converge from x = 0 within 0.1 s (error below 1 % of the initial top deflection from then on);
//  - the first estimate, from one frame, errs by less than 0.1 mm RMS over the DOFs (and more without the
//    first-frame estimate).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <tuple>
#include <string>

#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "estimator/simulation.hpp"
#include "model/building.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace hil::estimator;

constexpr double kSensorPeriod_s = 1e-3;
constexpr int kFramesPerControlPeriod = 10;  // 100 Hz control
constexpr double kConvergenceTime_s = 0.1;
constexpr double kConvergedFraction = 0.01;  // of the initial top deflection

struct Tower {
  hil::model::PhModel model;
  Eigen::RowVectorXd top;  // mean ux of the roof nodes
};

const Tower& paper_tower() {
  static const Tower tower = [] {
    Tower t;
    t.model = hil::model::load_model(hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml");
    t.top = Eigen::RowVectorXd::Zero(t.model.n_state());
    int count = 0;
    for (int i : hil::model::dofs_at_top_level(t.model))
      if (t.model.dofs[static_cast<size_t>(i)].component == 0) ++count;
    for (int i : hil::model::dofs_at_top_level(t.model))
      if (t.model.dofs[static_cast<size_t>(i)].component == 0) t.top(t.model.n_dof() + i) = 1.0 / count;
    return t;
  }();
  return tower;
}

struct Errors {
  double rms_kf = 0.0, rms_mhe = 0.0;     // over t >= kConvergenceTime_s
  double max_kf = 0.0, max_mhe = 0.0;     // over t >= kConvergenceTime_s
};

// first_frame: the default first-frame estimate (EstimationModelOptions::first_frame_estimate); the three
// comparisons below run without it, from the prior alone, the start they were written for.
Errors simulate_and_estimate(double spike_fraction, uint64_t seed, bool first_frame) {
  const Tower& tower = paper_tower();
  EstimationModelOptions eo;  // defaults: 12 modes, process noise 100 N^2 s
  eo.sample_period_s = kSensorPeriod_s;
  eo.first_frame_estimate = first_frame;
  const EstimationModel em = make_estimation_model(tower.model, eo);
  SimulationOptions so;
  so.duration_s = 1.0;
  so.sample_period_s = kSensorPeriod_s;
  so.seed = seed;
  so.spike_fraction = spike_fraction;
  const SimulatedRun run = simulate_sensors(tower.model, tower.model.x0, so);
  SteadyStateKalmanFilter kf(em);
  MovingHorizonEstimator mhe(em, MheOptions{});  // defaults: window 10, Huber at 3 sigma
  Errors e;
  int samples = 0;
  for (size_t k = 0; k < run.frames.size(); ++k) {
    kf.add_frame(run.frames[k]);
    mhe.add_frame(run.frames[k]);
    if (k % kFramesPerControlPeriod != 0) continue;
    const double truth = tower.top.dot(run.x_true[k]);
    const double e_kf = tower.top.dot(kf.estimate().x_full) - truth;
    const double e_mhe = tower.top.dot(mhe.estimate().x_full) - truth;
    if (run.t_s[k] < kConvergenceTime_s - 1e-9) continue;
    e.rms_kf += e_kf * e_kf;
    e.rms_mhe += e_mhe * e_mhe;
    e.max_kf = std::max(e.max_kf, std::abs(e_kf));
    e.max_mhe = std::max(e.max_mhe, std::abs(e_mhe));
    ++samples;
  }
  e.rms_kf = std::sqrt(e.rms_kf / samples);
  e.rms_mhe = std::sqrt(e.rms_mhe / samples);
  return e;
}

// Each case is run once per test binary (the tests below share some; the unit tests also run under the
// sanitizers).
Errors run_scenario(double spike_fraction, uint64_t seed, bool first_frame = false) {
  static std::map<std::tuple<double, uint64_t, bool>, Errors> cache;
  const auto key = std::make_tuple(spike_fraction, seed, first_frame);
  auto it = cache.find(key);
  if (it == cache.end()) it = cache.emplace(key, simulate_and_estimate(spike_fraction, seed, first_frame)).first;
  return it->second;
}

TEST(EstimatorAccuracy, GaussianNoiseMheWithinTenPercentOfKalman) {
  const Errors e = run_scenario(0.0, 21);
  RecordProperty("rms_kf_m", std::to_string(e.rms_kf));
  RecordProperty("rms_mhe_m", std::to_string(e.rms_mhe));
  EXPECT_LE(e.rms_mhe, 1.10 * e.rms_kf) << "MHE " << e.rms_mhe << " m, KF " << e.rms_kf << " m";
}

TEST(EstimatorAccuracy, SpikesMheAtMostHalfTheKalmanError) {
  const Errors e = run_scenario(0.02, 22);
  RecordProperty("rms_kf_m", std::to_string(e.rms_kf));
  RecordProperty("rms_mhe_m", std::to_string(e.rms_mhe));
  EXPECT_LE(e.rms_mhe, 0.5 * e.rms_kf) << "MHE " << e.rms_mhe << " m, KF " << e.rms_kf << " m";
}

TEST(EstimatorAccuracy, BothConvergeFromTheUndeflectedStateWithinATenthOfASecond) {
  const Errors e = run_scenario(0.0, 23);
  const double top0 = std::abs(paper_tower().top.dot(paper_tower().model.x0));
  RecordProperty("max_kf_m", std::to_string(e.max_kf));
  RecordProperty("max_mhe_m", std::to_string(e.max_mhe));
  RecordProperty("top0_m", std::to_string(top0));
  ASSERT_GT(top0, 1e-3);  // the wind deflection is there to converge to
  EXPECT_LT(e.max_kf, kConvergedFraction * top0) << "KF error after 0.1 s " << e.max_kf << " m of " << top0;
  EXPECT_LT(e.max_mhe, kConvergedFraction * top0) << "MHE error after 0.1 s " << e.max_mhe << " m of " << top0;
}

// With the first-frame estimate (the default) the errors from 0.1 s are below those from the prior alone, for
// both estimators, with and without spikes (measured on seed 21: KF 0.70 um against 10.7 um, MHE 1.19 against 5.6;
// at that level the MHE is no longer always within 10 % of the KF, which the comparison above checks without it).
TEST(EstimatorAccuracy, FirstFrameEstimateLowersTheErrorAfterATenthOfASecond) {
  for (const double spikes : {0.0, 0.02}) {
    const uint64_t seed = spikes > 0.0 ? 22 : 21;  // the cases of the two comparisons above
    const Errors with = run_scenario(spikes, seed, true);
    const Errors without = run_scenario(spikes, seed, false);
    const std::string tag = spikes > 0.0 ? "_spikes" : "";
    RecordProperty("rms_kf" + tag + "_um", std::to_string(with.rms_kf * 1e6));
    RecordProperty("rms_mhe" + tag + "_um", std::to_string(with.rms_mhe * 1e6));
    RecordProperty("rms_kf" + tag + "_without_um", std::to_string(without.rms_kf * 1e6));
    RecordProperty("rms_mhe" + tag + "_without_um", std::to_string(without.rms_mhe * 1e6));
    EXPECT_LT(with.rms_kf, without.rms_kf) << "spikes " << spikes;
    EXPECT_LT(with.rms_mhe, without.rms_mhe) << "spikes " << spikes;
    EXPECT_LT(with.max_mhe, kConvergedFraction * std::abs(paper_tower().top.dot(paper_tower().model.x0)));
  }
}

// The first estimate, from one frame (EstimationModelOptions::first_frame_estimate, the default): RMS
// displacement error over the DOFs (the launcher's estimation_error_below_m) below kFirstEstimateBound_m for the
// KF and the MHE; without it (the prior and the reduced model alone) the same frame gives more than that bound
// (measured 0.52 mm), so the bound does tell the two apart. A 50-sigma spike on a stroke of that frame is left out.
constexpr double kFirstEstimateBound_m = 1e-4;  // the goal; measured 56 um (seeds 100..102)

double first_estimate_error(bool first_frame, const std::string& method, const Frame& frame,
                            const Eigen::VectorXd& x_true, int* rejected = nullptr) {
  const Tower& tower = paper_tower();
  EstimationModelOptions eo;
  eo.sample_period_s = kSensorPeriod_s;
  eo.first_frame_estimate = first_frame;
  const EstimationModel em = make_estimation_model(tower.model, eo);
  EXPECT_EQ(em.has_first_frame(), first_frame);
  if (rejected && first_frame)
    *rejected = em.estimate_first_frame(frame.y, valid_mask(em, frame), Eigen::VectorXd()).rejected;
  auto estimator = make_estimator(method, em, MheOptions{});
  estimator->add_frame(frame);
  const int n_dof = tower.model.n_dof();
  return std::sqrt((estimator->estimate().x_full - x_true).tail(n_dof).squaredNorm() / n_dof);
}

TEST(EstimatorAccuracy, FirstEstimateFromOneFrameWithinATenthOfAMillimetre) {
  for (const uint64_t seed : {100u, 101u}) {
    SimulationOptions so;
    so.duration_s = 0.0;  // frame 0 only
    so.sample_period_s = kSensorPeriod_s;
    so.seed = seed;
    const SimulatedRun run = simulate_sensors(paper_tower().model, paper_tower().model.x0, so);
    for (const std::string method : {"mhe", "kf"}) {
      const double with = first_estimate_error(true, method, run.frames[0], run.x_true[0]);
      const double without = first_estimate_error(false, method, run.frames[0], run.x_true[0]);
      RecordProperty("first_error_" + method + "_seed" + std::to_string(seed) + "_um", std::to_string(with * 1e6));
      RecordProperty("first_error_" + method + "_seed" + std::to_string(seed) + "_without_um",
                     std::to_string(without * 1e6));
      EXPECT_LT(with, kFirstEstimateBound_m) << method << ", seed " << seed;
      EXPECT_GT(without, kFirstEstimateBound_m) << method << ", seed " << seed << ": the bound would not tell";
    }
    // One 50-sigma spike on the first stroke.
    Frame spiked = run.frames[0];
    spiked.y(0) += 50.0 * paper_tower().model.sensors[0].noise_std;
    int rejected = 0;
    const double with_spike = first_estimate_error(true, "mhe", spiked, run.x_true[0], &rejected);
    RecordProperty("first_error_spike_seed" + std::to_string(seed) + "_um", std::to_string(with_spike * 1e6));
    EXPECT_GE(rejected, 1) << "seed " << seed;
    EXPECT_LT(with_spike, kFirstEstimateBound_m) << "seed " << seed;
  }
}

}  // namespace
