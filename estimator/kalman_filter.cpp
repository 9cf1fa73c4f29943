#include "estimator/kalman_filter.hpp"

#include <chrono>
#include <cmath>

namespace hil::estimator {

SteadyStateKalmanFilter::SteadyStateKalmanFilter(EstimationModel model)
    : model_(std::move(model)), gain_(steady_state_gain(model_)) {
  std_dev_full_ = model_.full_std_dev(gain_.Pf);
  reset(Eigen::VectorXd());
}

void SteadyStateKalmanFilter::reset(const Eigen::VectorXd& guess) {
  if (guess.size() != 0 && guess.size() != model_.n())
    throw std::invalid_argument("kf reset: guess has " + std::to_string(guess.size()) + " entries, the reduced state " +
                                std::to_string(model_.n()));
  x_ = guess.size() ? guess : Eigen::VectorXd::Zero(model_.n());
  xt_ = Eigen::VectorXd::Zero(2 * model_.truncated_modes());
  innovation_ = Eigen::VectorXd::Zero(model_.n_sensors());
  frames_ = 0;
  steady_ = false;
  P_ = model_.P0;
  Pf_ = model_.P0;
  frames_since_estimate_ = 0;
  busy_us_ = 0.0;
  last_residual_ = 0.0;
}

void SteadyStateKalmanFilter::add_frame(const Frame& frame) {
  check_frame(model_, frame);
  const auto t0 = std::chrono::steady_clock::now();
  if (frames_ > 0) {  // the first frame's prior is the guess, with covariance P0
    x_ = model_.Ad * x_ + model_.Bd * frame.u_N;
    model_.step_truncated(xt_, frame.u_N);
    if (!steady_) P_ = predict_covariance(model_, Pf_);
  }
  // The first frame with the first-frame estimate (EstimationModel::estimate_first_frame): the state, its
  // covariance and the truncated modes' state come from this frame's readings; no update with them again.
  const bool first_frame_estimate = frames_ == 0 && model_.has_first_frame();
  if (first_frame_estimate) {
    const EstimationModel::FirstFrameEstimate ff = model_.estimate_first_frame(frame.y, valid_mask(model_, frame), x_);
    x_ = ff.x;
    xt_ = ff.xt;
    Pf_ = ff.P;
  }
  // The readings less the truncated modes' forced response (zero without it: EstimationModel::truncated).
  const Eigen::VectorXd y = model_.truncated_modes() ? Eigen::VectorXd(frame.y - model_.truncated_output(xt_)) : frame.y;
  if (!steady_ && frames_ > 0 && reached_steady_state(gain_, P_)) steady_ = true;
  innovation_.noalias() = y - model_.C * x_;
  for (int i = 0; i < model_.n_sensors(); ++i)
    if (!frame_valid(frame, i)) innovation_(i) = 0.0;
  if (first_frame_estimate) {
    // x_ and Pf_ are the first frame's estimate already.
  } else if (steady_) {
    x_.noalias() += gain_.K * innovation_;
  } else {
    const MeasurementUpdate u = measurement_update(model_, P_, valid_mask(model_, frame));
    x_.noalias() += u.K * innovation_;
    Pf_ = u.Pf;
  }
  // Residual after the update, whitened, over the valid sensors.
  double sum = 0.0;
  int count = 0;
  for (int i = 0; i < model_.n_sensors(); ++i) {
    if (!frame_valid(frame, i)) continue;
    const double e = (y(i) - model_.C.row(i).dot(x_)) / model_.noise_std(i);
    sum += e * e;
    ++count;
  }
  last_residual_ = count ? std::sqrt(sum / count) : 0.0;
  ++frames_;
  ++frames_since_estimate_;
  busy_us_ += std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

Estimate SteadyStateKalmanFilter::estimate() {
  Estimate e;
  e.x_reduced = x_;
  e.x_full = model_.to_full(x_) + model_.truncated_full(xt_);
  e.loads = model_.loads(x_);
  e.std_dev = steady_ ? std_dev_full_ : model_.full_std_dev(Pf_);
  e.residual = last_residual_;
  e.solve_us = busy_us_;
  e.iterations = frames_since_estimate_;
  e.frames = frames_;
  busy_us_ = 0.0;
  frames_since_estimate_ = 0;
  return e;
}

}  // namespace hil::estimator
