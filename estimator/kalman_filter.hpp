#pragma once
// The baseline estimator: a steady-state Kalman filter on the (reduced) midpoint-discretised model, with the
// measured cylinder forces as known inputs.
//
//   predict  x-[k] = Ad x+[k-1] + Bd u[k]
//   update   x+[k] = x-[k] + K (y[k] - C x-[k])          (invalid sensors: their innovation is set to 0)
//
// K is the gain of the discrete algebraic Riccati equation solved once at construction
// (steady_state_gain, estimator/state_estimator.hpp); Estimate::std_dev comes from its filtered covariance.
// Start-up: from reset() the filter runs the time-varying Riccati recursion from the initial covariance P0
// (so a wrong guess is corrected within a few frames) until its covariance reaches the steady state, then it
// uses the steady-state gain. A gain computed for all sensors is not optimal when some are invalid; the
// filter stays stable as long as the valid ones detect the model. Cost per frame: two n x n and one n x n_sensors matrix-vector products.
// Gaussian noise is what it is optimal for; a spike of 50 sigma moves the estimate by K times the spike.

#include <string>

#include "estimator/state_estimator.hpp"

namespace hil::estimator {

class SteadyStateKalmanFilter final : public StateEstimator {
 public:
  explicit SteadyStateKalmanFilter(EstimationModel model);
  SteadyStateKalmanFilter(const SteadyStateKalmanFilter&) = delete;
  SteadyStateKalmanFilter& operator=(const SteadyStateKalmanFilter&) = delete;

  void reset(const Eigen::VectorXd& x_reduced_guess) override;
  void add_frame(const Frame& frame) override;
  Estimate estimate() override;
  std::string method() const override { return "kf"; }
  const EstimationModel& model() const override { return model_; }
  const SteadyStateGain& gain() const { return gain_; }
  // True once the start-up has ended and the steady-state gain is in use.
  bool steady() const { return steady_; }

 private:
  EstimationModel model_;
  SteadyStateGain gain_;
  Eigen::VectorXd std_dev_full_;
  Eigen::VectorXd x_;            // filtered estimate x+[k] (or the prior before the first frame)
  Eigen::VectorXd xt_;           // the truncated modes' forced response at frame k (EstimationModel::truncated)
  Eigen::VectorXd innovation_;   // scratch
  bool steady_ = false;          // false during the start-up (time-varying gain)
  Eigen::MatrixXd P_;            // start-up: prediction covariance of the current frame
  Eigen::MatrixXd Pf_;           // start-up: filtered covariance
  double last_residual_ = 0.0;
  double busy_us_ = 0.0;         // time in add_frame since the last estimate()
  int frames_since_estimate_ = 0;
  int frames_ = 0;
};

}  // namespace hil::estimator
