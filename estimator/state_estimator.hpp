#pragma once
// The interface shared by the estimators (the moving-horizon estimator, estimator/mhe.hpp, and its baseline,
// the steady-state Kalman filter, estimator/kalman_filter.hpp), and what flows in and out of them.
//
// Lifecycle: construct on an EstimationModel, reset(guess) (optional: the default guess is x = 0, the
// undeflected structure), then for every sensor frame in time order add_frame(frame), and whenever an
// estimate is wanted (at the control rate) estimate(). add_frame is cheap for both; the MHE solves its
// window in estimate(), the Kalman filter updates in add_frame. Frames must come at the model's sample
// period; a lost frame is passed as a frame with every sensor invalid (the estimators then predict).
//
// Inputs: Frame::u_N is the force vector (the cylinders' measured forces, N, one per actuator) that acted
// over the sample interval ending at this frame, i.e. x[k] = Ad x[k-1] + Bd u(frame k). It is ignored for
// the very first frame after reset().

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "estimator/estimation_model.hpp"

namespace hil::estimator {

struct Frame {
  Eigen::VectorXd y;          // n_sensors readings, SI units, in the building file's sensor order
  std::vector<bool> valid;    // n_sensors; empty means all valid. An invalid reading is ignored.
  Eigen::VectorXd u_N;        // n_inputs forces over the interval before this frame
};

struct Estimate {
  Eigen::VectorXd x_reduced;  // estimator state (reduced coordinates)
  Eigen::VectorXd x_full;     // V x_reduced: the full state (p, q) for the MPC
  Eigen::VectorXd loads;      // the unknown loads' estimate (EstimationModel::loads; empty without them)
  Eigen::VectorXd std_dev;    // per full-state entry: sqrt(diag(V P V^T)), P the filtered covariance
  double residual = 0.0;      // RMS of the whitened residuals (y - C x)/noise_std of the latest frame's valid sensors
  double solve_us = 0.0;      // wall time spent in this estimate() (MHE: the solve; KF: the updates since the last call)
  int iterations = 0;         // MHE: solver iterations; KF: frames processed since the last call
  int frames = 0;             // frames processed since reset()
  // Outlier report (MHE; the Kalman filter rejects nothing and leaves these at 0 / -1): readings of the frames
  // added since the previous estimate() whose robust weight after this solve is below kOutlierWeight, and the
  // worst of them (sensor index, whitened residual |y_i - C_i x| / sigma_i).
  int outliers = 0;
  int worst_outlier_sensor = -1;
  double worst_outlier_sigma = 0.0;
};

// A reading whose robust weight sqrt(rho'(r^2)) falls below this counts as an outlier in Estimate::outliers
// (Huber at 3 sigma: a residual beyond 12 sigma; Gaussian noise alone never gets there).
inline constexpr double kOutlierWeight = 0.5;

class StateEstimator {
 public:
  virtual ~StateEstimator() = default;
  // Forgets all frames; the next frame's state has prior mean x_reduced_guess (empty: zero) with the
  // steady-state covariance.
  virtual void reset(const Eigen::VectorXd& x_reduced_guess) = 0;
  // Throws std::invalid_argument if y or u_N has the wrong size or a valid reading is not finite.
  virtual void add_frame(const Frame& frame) = 0;
  virtual Estimate estimate() = 0;
  virtual std::string method() const = 0;
  virtual const EstimationModel& model() const = 0;
};

// The steady-state Kalman gain of an EstimationModel: the discrete algebraic Riccati equation
//   P = Ad P Ad^T - Ad P C^T (C P C^T + R)^-1 C P Ad^T + Qd,   R = diag(noise_std^2),
// solved by the structure-preserving doubling algorithm (quadratic convergence; Chu et al. 2004), its
// residual checked. P is the one-step prediction covariance; Pf = (I - K C) P the filtered one.
struct SteadyStateGain {
  Eigen::MatrixXd P;           // prediction covariance
  Eigen::MatrixXd Pf;          // filtered covariance
  Eigen::MatrixXd K;           // n x n_sensors gain
  Eigen::VectorXd innovation_std;  // sqrt(diag(C P C^T + R))
  int doubling_steps = 0;
  double riccati_residual = 0.0;   // |P - Riccati(P)|_max / |P|_max
};
// Throws std::runtime_error if the doubling does not converge (an undetectable model).
SteadyStateGain steady_state_gain(const EstimationModel& model);

// The start-up: both estimators begin as time-varying Kalman filters from the initial covariance P0
// (EstimationModel::P0, an uninformative guess), so a wrong initial guess is corrected within a few frames
// instead of at the steady-state filter's slow rate; once the prediction covariance has reached the
// steady-state one (per entry within kSteadyStateTolerance of its scale) they switch to the steady-state gain.
inline constexpr double kSteadyStateTolerance = 1e-6;

// One Kalman measurement update of the prediction covariance P with the valid sensors only (Joseph form).
struct MeasurementUpdate {
  Eigen::MatrixXd K;               // n x n_sensors; zero columns for invalid sensors
  Eigen::MatrixXd Pf;              // filtered covariance
  Eigen::VectorXd innovation_std;  // n_sensors; 0 for invalid sensors
};
// With weights (n_sensors, in [0, 1]) reading i counts with noise noise_std_i / weight_i (weight 0: ignored).
MeasurementUpdate measurement_update(const EstimationModel& model, const Eigen::MatrixXd& P,
                                     const std::vector<char>& valid, const Eigen::VectorXd* weights = nullptr);
// Ad Pf Ad^T + Qd.
Eigen::MatrixXd predict_covariance(const EstimationModel& model, const Eigen::MatrixXd& Pf);
// True when P is within kSteadyStateTolerance of the steady-state prediction covariance.
bool reached_steady_state(const SteadyStateGain& gain, const Eigen::MatrixXd& P);
std::vector<char> valid_mask(const EstimationModel& model, const Frame& frame);

// Checks a frame against the model (sizes, finite valid readings and forces); throws std::invalid_argument.
void check_frame(const EstimationModel& model, const Frame& frame);
inline bool frame_valid(const Frame& f, int i) { return f.valid.empty() || f.valid[static_cast<size_t>(i)]; }

// Which estimator: "kf" or "mhe" (see estimator/mhe.hpp for MheOptions).
struct MheOptions;
std::unique_ptr<StateEstimator> make_estimator(const std::string& method, const EstimationModel& model,
                                               const MheOptions& mhe_options);

}  // namespace hil::estimator
