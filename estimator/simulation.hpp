#pragma once
// Sensor data for testing and benchmarking the estimators without a plant process: the full model stepped
// with the implicit midpoint rule (model/ph_model.hpp) at the sensor period, sensors C x plus seeded
// Gaussian noise of each sensor's noise_std, optionally spikes (outliers) and random known inputs.
//
//   hil::estimator::SimulationOptions opt;  opt.seed = 7;  opt.spike_fraction = 0.02;
//   hil::estimator::SimulatedRun run = hil::estimator::simulate_sensors(model, model.x0, opt);
//   // run.frames[k] goes to StateEstimator::add_frame, run.x_true[k] is the full state at that frame.
//
// The same seed gives the same run (std::mt19937_64, its distributions drawn in a fixed order).

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Dense>

#include "estimator/state_estimator.hpp"
#include "model/ph_model.hpp"

namespace hil::estimator {

struct SimulationOptions {
  double duration_s = 1.0;         // frames at t = 0, h, 2h, ... <= duration_s
  double sample_period_s = 1e-3;
  uint64_t seed = 1;
  // Each reading is, independently with this probability, replaced by the true value plus or minus
  // spike_sigma noise standard deviations (random sign).
  double spike_fraction = 0.0;
  double spike_sigma = 50.0;
  // Known inputs: every input_hold_s each actuator force is drawn uniformly from [-input_force_N,
  // input_force_N] (0: free decay). They drive the truth and are reported in Frame::u_N.
  double input_force_N = 0.0;
  double input_hold_s = 0.01;
  // An unknown external load (not in Frame::u_N): nodal forces f(t) (n_dof, N), held over each step at its
  // value at the step's midpoint time; empty: none. E.g. plant_sim's wind field or ground motion
  // (plant_sim/excitation.hpp) as pattern * signals(t).
  std::function<Eigen::VectorXd(double t_s)> external_force_N;
};

struct SimulatedRun {
  std::vector<double> t_s;
  std::vector<Eigen::VectorXd> x_true;  // full state at each frame
  std::vector<Frame> frames;
  int spikes = 0;                       // readings replaced by spikes
};

// Throws std::invalid_argument if the model has no sensors or x0 has the wrong size.
SimulatedRun simulate_sensors(const model::PhModel& full, const Eigen::VectorXd& x0, const SimulationOptions& options);

}  // namespace hil::estimator
