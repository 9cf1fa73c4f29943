#pragma once
// Moving-horizon estimation on Ceres over the (reduced) midpoint-discretised building model, robust to
// outliers in the sensor readings.
//
// Window: the latest N = MheOptions::window sensor frames k-N+1 .. k. Variables: the reduced states
// x_0 .. x_{N-1} at those frames (N parameter blocks of size n). The cost is
//
//   | L_P^-1 (x_0 - xbar_0) |^2                                  arrival cost, P = L_P L_P^T
// + sum_j | L_Q^-1 (x_{j+1} - Ad x_j - Bd u_{j+1}) |^2            process noise, Qd = L_Q L_Q^T
// + sum_j sum_i rho( ((y_{j,i} - C_i x_j) / sigma_i)^2 )          measurement noise, robust loss rho
//
// with u the measured cylinder forces (known inputs), Qd the model's process-noise covariance, sigma_i the
// sensors' weights (noise_std and model error, estimator/estimation_model.hpp) and P the arrival covariance.
// rho is ceres::HuberLoss (quadratic up to loss_scale sigma, linear beyond: bounded influence) or
// ceres::CauchyLoss (redescending: a 50-sigma spike has almost no influence), applied to every scalar
// reading on its own, so a spike in one sensor is down-weighted alone. Invalid readings contribute nothing.
//
// How it is solved: iteratively reweighted least squares on Ceres. The model is linear, so for fixed weights
// the problem is linear least squares and one Gauss-Newton step (one Ceres iteration) solves it; after each
// step every reading gets the weight sqrt(rho'(r^2)) from the Ceres loss at its residual, until the weights
// settle (MheOptions::weight_tolerance) or max_iterations passes. Measured first with the losses inside
// Ceres (one residual block per reading): on the paper tower, whose strokes and strains are far more
// precise than the reduced model, Levenberg-Marquardt with the robustified Jacobians stalled at its iteration
// limit far from the optimum, and 1440 scalar blocks per window cost ~15 ms; the reweighted form converges
// in two or three steps with one residual block per frame.
//
// Why states as variables with dynamics residuals rather than the condensed form (x_0 and the process
// noise as variables, states eliminated): the Jacobian stays block-sparse (each residual touches one or two
// neighbouring states), so the normal equations are block tridiagonal and SPARSE_NORMAL_CHOLESKY costs
// O(N n^3); the condensed form has a dense Jacobian (every reading depends on x_0 and all earlier noise)
// and costs O(N^2 n^2 n_sensors) to form. It also keeps the cost functions trivial and their Jacobians
// constant, and Qd, which is positive definite, can be whitened directly.
//
// Arrival cost: a Kalman update of the prior. When frame k-N leaves the window, its readings update the
// prior, xbar <- Ad (xbar + K (y - C xbar)) + Bd u, each reading counted with the robust weight the last
// solve gave it (noise sigma_i / w_i: a spike, w ~ 0, does not enter the prior), so the prior is the Kalman
// filter of what the MHE accepted, running N frames behind. Its covariance P starts at the model's P0 (the
// uncertain initial guess) and follows the Riccati recursion until it reaches the steady state, then stays
// at the steady-state prediction covariance (a frame with down-weighted readings gets a one-off weighted
// gain). With no robust loss and Gaussian noise the MHE's estimate of x_{N-1} equals the Kalman filter's.
// A frame must be in the window at one solve at least (window >= frames between estimate() calls) for its
// weights to be known; otherwise it enters the prior with weight 1.

// Warm start: the window slides; the solved states and robust weights shift with it, new frames are
// initialised by the model prediction and (after the first solve) get the weights of their residuals at
// that prediction, so the solver starts at the previous solution and a fresh spike is down-weighted at once.
// The problem (its parameter and residual blocks) is built once the window is full and reused; only the
// data change.
//
// Truncated modes (EstimationModel::truncated): their forced response is stepped with every frame's force and
// taken off its readings as the frame is added; every term above works on the corrected readings, and the
// estimate's full state adds the response at the newest frame.
//
// Estimate::std_dev reports the Kalman filter's steady-state filtered covariance (the MHE's covariance at
// the optimum under Gaussian noise; during the start-up the arrival filter's filtered covariance), not a
// per-solve covariance.

#include <memory>
#include <string>
#include <vector>

#include "estimator/state_estimator.hpp"

namespace hil::estimator {

enum class RobustLoss { kNone, kHuber, kCauchy };
RobustLoss parse_robust_loss(const std::string& name);  // "none" | "huber" | "cauchy"; throws otherwise
const char* robust_loss_name(RobustLoss loss);

// Ceres' linear solver for the Gauss-Newton steps: the normal equations are block tridiagonal in time, so the
// sparse Cholesky (SuiteSparse) is the default; the dense ones are there to measure against (bench_estimator).
enum class MheLinearSolver { kSparseNormalCholesky, kDenseNormalCholesky, kDenseQr };
MheLinearSolver parse_linear_solver(const std::string& name);  // "sparse_normal_cholesky" | "dense_normal_cholesky" | "dense_qr"
const char* linear_solver_name(MheLinearSolver solver);

// What the last solve did (from Ceres' summary).
struct MheSolveInfo {
  int iterations = 0;          // reweighting passes
  double initial_cost = 0.0;   // Ceres' cost (1/2 the sum above) at the warm start
  double final_cost = 0.0;
  bool usable = false;         // Ceres reports the solution usable (converged or hit the iteration limit)
  std::string report;          // Ceres' one-line report
};

struct MheOptions {
  int window = 10;                         // N sensor frames (>= sensor frames per control period)
  RobustLoss loss = RobustLoss::kHuber;
  double loss_scale = 3.0;                 // in noise standard deviations (Huber's a, Cauchy's b)
  MheLinearSolver linear_solver = MheLinearSolver::kSparseNormalCholesky;
  int max_iterations = 4;                  // reweighting passes (one Gauss-Newton step each) per solve
  double weight_tolerance = 0.05;          // stop when no robust weight changes by more than this
};

class MovingHorizonEstimator final : public StateEstimator {
 public:
  MovingHorizonEstimator(EstimationModel model, MheOptions options);
  ~MovingHorizonEstimator() override;
  MovingHorizonEstimator(const MovingHorizonEstimator&) = delete;
  MovingHorizonEstimator& operator=(const MovingHorizonEstimator&) = delete;

  void reset(const Eigen::VectorXd& x_reduced_guess) override;
  void add_frame(const Frame& frame) override;
  // Solves the window (the first time after the window has grown: builds the Ceres problem).
  Estimate estimate() override;
  std::string method() const override { return "mhe"; }
  const EstimationModel& model() const override { return model_; }
  const MheOptions& options() const { return options_; }
  const SteadyStateGain& gain() const { return gain_; }
  const MheSolveInfo& last_solve() const { return last_solve_; }
  // Frames in the window now (<= options().window).
  int frames_in_window() const { return count_; }
  // True once the arrival cost's covariance has reached the steady state.
  bool steady() const { return steady_; }

 private:
  class ArrivalCost;
  class DynamicsCost;
  class MeasurementCost;
  struct Solver;  // the Ceres problem, its cost functions and options (Ceres stays out of this header)
  void build_problem();
  void set_arrival_weight();  // arrival_sqrt_info_ = L^-1 with prior_cov_ = L L^T

  EstimationModel model_;
  MheOptions options_;
  SteadyStateGain gain_;
  Eigen::VectorXd std_dev_full_;

  // Whitening, computed once.
  Eigen::MatrixXd arrival_sqrt_info_;   // L_P^-1
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> dyn_next_;  // L_Q^-1
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> dyn_prev_;  // -L_Q^-1 Ad
  Eigen::MatrixXd dyn_input_;                                                         // L_Q^-1 Bd
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c_white_;   // C_i / sigma_i

  // The window, oldest first; count_ frames are in use. x_[j] are Ceres parameter blocks: their storage
  // is allocated once and never moves.
  int count_ = 0;
  std::vector<Eigen::VectorXd> x_;
  std::vector<Eigen::VectorXd> y_;        // raw readings
  std::vector<Eigen::VectorXd> y_white_;  // y / sigma, 0 where invalid
  std::vector<std::vector<char>> valid_;
  std::vector<Eigen::VectorXd> weight_;   // robust weights sqrt(rho'(r^2)) of the readings, 0 where invalid
  std::vector<Eigen::VectorXd> u_;        // force over the interval before frame j
  Eigen::VectorXd xt_;                    // the truncated modes' forced response at the newest frame
  Eigen::VectorXd prior_mean_;            // xbar_0, for x_[0]
  Eigen::MatrixXd prior_cov_;             // its covariance (start-up: time-varying; then the steady state)
  Eigen::MatrixXd prior_filtered_cov_;    // start-up: the arrival filter's last filtered covariance
  bool steady_ = false;
  bool solved_once_ = false;              // a solve since reset(): predictions start from a solved state
  int frames_ = 0;
  int new_frames_ = 0;                    // frames added since the last estimate() (its outlier report)

  std::unique_ptr<Solver> solver_;
  int built_for_count_ = -1;
  MheSolveInfo last_solve_;
};

}  // namespace hil::estimator
