#include "estimator/mhe.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include <ceres/ceres.h>

#include "estimator/kalman_filter.hpp"

namespace hil::estimator {

namespace {
using RowMajorMap = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;
constexpr double kGaussNewtonTrustRadius = 1e16;  // = Ceres' largest radius: LM is Gauss-Newton (the model is linear)
constexpr double kGradientTolerance = 1e-12;
constexpr double kFunctionTolerance = 1e-12;
constexpr double kOutlierGate = 10.0;  // in loss scales: a new reading this far off the prediction is a spike
constexpr double kParameterTolerance = 1e-10;
}  // namespace

RobustLoss parse_robust_loss(const std::string& name) {
  if (name == "none") return RobustLoss::kNone;
  if (name == "huber") return RobustLoss::kHuber;
  if (name == "cauchy") return RobustLoss::kCauchy;
  throw std::invalid_argument("robust loss '" + name + "' is unknown; use huber, cauchy or none");
}

MheLinearSolver parse_linear_solver(const std::string& name) {
  if (name == "sparse_normal_cholesky") return MheLinearSolver::kSparseNormalCholesky;
  if (name == "dense_normal_cholesky") return MheLinearSolver::kDenseNormalCholesky;
  if (name == "dense_qr") return MheLinearSolver::kDenseQr;
  throw std::invalid_argument("linear solver '" + name +
                              "' is unknown; use sparse_normal_cholesky, dense_normal_cholesky or dense_qr");
}

const char* linear_solver_name(MheLinearSolver solver) {
  switch (solver) {
    case MheLinearSolver::kSparseNormalCholesky: return "sparse_normal_cholesky";
    case MheLinearSolver::kDenseNormalCholesky: return "dense_normal_cholesky";
    case MheLinearSolver::kDenseQr: return "dense_qr";
  }
  return "?";
}

struct MovingHorizonEstimator::Solver {
  std::vector<std::unique_ptr<ceres::CostFunction>> costs;
  std::unique_ptr<ceres::LossFunction> loss;
  std::unique_ptr<ceres::Problem> problem;
  ceres::Solver::Options options;
  ceres::Solver::Summary summary;
};

const char* robust_loss_name(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::kNone: return "none";
    case RobustLoss::kHuber: return "huber";
    case RobustLoss::kCauchy: return "cauchy";
  }
  return "?";
}

// |L_P^-1 (x_0 - xbar_0)|^2.
class MovingHorizonEstimator::ArrivalCost final : public ceres::CostFunction {
 public:
  explicit ArrivalCost(const MovingHorizonEstimator& mhe) : mhe_(mhe) {
    set_num_residuals(mhe.model_.n());
    mutable_parameter_block_sizes()->push_back(mhe.model_.n());
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int n = mhe_.model_.n();
    Eigen::Map<const Eigen::VectorXd> x0(parameters[0], n);
    Eigen::Map<Eigen::VectorXd>(residuals, n).noalias() = mhe_.arrival_sqrt_info_ * (x0 - mhe_.prior_mean_);
    if (jacobians && jacobians[0]) RowMajorMap(jacobians[0], n, n) = mhe_.arrival_sqrt_info_;
    return true;
  }

 private:
  const MovingHorizonEstimator& mhe_;
};

// |L_Q^-1 (x_{j+1} - Ad x_j - Bd u_{j+1})|^2: parameters (x_j, x_{j+1}).
class MovingHorizonEstimator::DynamicsCost final : public ceres::CostFunction {
 public:
  DynamicsCost(const MovingHorizonEstimator& mhe, int j) : mhe_(mhe), j_(j) {
    set_num_residuals(mhe.model_.n());
    mutable_parameter_block_sizes()->push_back(mhe.model_.n());
    mutable_parameter_block_sizes()->push_back(mhe.model_.n());
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int n = mhe_.model_.n();
    Eigen::Map<const Eigen::VectorXd> xj(parameters[0], n);
    Eigen::Map<const Eigen::VectorXd> xj1(parameters[1], n);
    Eigen::Map<Eigen::VectorXd> r(residuals, n);
    r.noalias() = mhe_.dyn_next_ * xj1;
    r.noalias() += mhe_.dyn_prev_ * xj;
    r.noalias() -= mhe_.dyn_input_ * mhe_.u_[static_cast<size_t>(j_ + 1)];
    if (jacobians) {
      if (jacobians[0]) RowMajorMap(jacobians[0], n, n) = mhe_.dyn_prev_;
      if (jacobians[1]) RowMajorMap(jacobians[1], n, n) = mhe_.dyn_next_;
    }
    return true;
  }

 private:
  const MovingHorizonEstimator& mhe_;
  int j_;
};

// The readings of frame j: w_{j,i} (y_{j,i} - C_i x_j) / sigma_i, with w the robust weight of each
// reading (0 when invalid).
class MovingHorizonEstimator::MeasurementCost final : public ceres::CostFunction {
 public:
  MeasurementCost(const MovingHorizonEstimator& mhe, int j) : mhe_(mhe), j_(j) {
    set_num_residuals(mhe.model_.n_sensors());
    mutable_parameter_block_sizes()->push_back(mhe.model_.n());
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const int n = mhe_.model_.n();
    const int ns = mhe_.model_.n_sensors();
    const auto j = static_cast<size_t>(j_);
    Eigen::Map<const Eigen::VectorXd> x(parameters[0], n);
    Eigen::Map<Eigen::VectorXd> r(residuals, ns);
    const Eigen::VectorXd& w = mhe_.weight_[j];
    r.noalias() = mhe_.y_white_[j] - mhe_.c_white_ * x;
    r.array() *= w.array();
    if (jacobians && jacobians[0]) RowMajorMap(jacobians[0], ns, n) = -(w.asDiagonal() * mhe_.c_white_);
    return true;
  }

 private:
  const MovingHorizonEstimator& mhe_;
  int j_;
};

MovingHorizonEstimator::MovingHorizonEstimator(EstimationModel model, MheOptions options)
    : model_(std::move(model)), options_(options), gain_(steady_state_gain(model_)),
      solver_(std::make_unique<Solver>()) {
  if (options_.window < 2)
    throw std::invalid_argument("mhe: window must hold at least 2 frames (got " + std::to_string(options_.window) + ")");
  if (options_.loss != RobustLoss::kNone && !(options_.loss_scale > 0.0))
    throw std::invalid_argument("mhe: loss_scale must be positive (in noise standard deviations)");
  if (options_.max_iterations < 1) throw std::invalid_argument("mhe: max_iterations must be at least 1");
  if (!(options_.weight_tolerance > 0.0)) throw std::invalid_argument("mhe: weight_tolerance must be positive");
  const int n = model_.n();
  const int ns = model_.n_sensors();
  std_dev_full_ = model_.full_std_dev(gain_.Pf);

  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  Eigen::LLT<Eigen::MatrixXd> llt_q(model_.Qd);
  if (llt_q.info() != Eigen::Success)
    throw std::runtime_error("mhe: Qd is not positive definite; raise the process noise");
  const Eigen::MatrixXd Lq_inv = llt_q.matrixL().solve(I);
  dyn_next_ = Lq_inv;
  dyn_prev_ = -Lq_inv * model_.Ad;
  dyn_input_ = Lq_inv * model_.Bd;
  c_white_ = model_.noise_std.cwiseInverse().asDiagonal() * model_.C;

  const auto N = static_cast<size_t>(options_.window);
  x_.assign(N, Eigen::VectorXd::Zero(n));
  y_.assign(N, Eigen::VectorXd::Zero(ns));
  y_white_.assign(N, Eigen::VectorXd::Zero(ns));
  valid_.assign(N, std::vector<char>(static_cast<size_t>(ns), 0));
  weight_.assign(N, Eigen::VectorXd::Zero(ns));
  u_.assign(N, Eigen::VectorXd::Zero(model_.n_inputs()));

  switch (options_.loss) {
    case RobustLoss::kNone: break;
    case RobustLoss::kHuber: solver_->loss = std::make_unique<ceres::HuberLoss>(options_.loss_scale); break;
    case RobustLoss::kCauchy: solver_->loss = std::make_unique<ceres::CauchyLoss>(options_.loss_scale); break;
  }
  auto& so = solver_->options;
  switch (options_.linear_solver) {
    case MheLinearSolver::kSparseNormalCholesky:
      so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
      // Eigen's sparse Cholesky: measured ~30 % faster than SuiteSparse per solve at this size (240 variables).
      so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
      break;
    case MheLinearSolver::kDenseNormalCholesky: so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY; break;
    case MheLinearSolver::kDenseQr: so.linear_solver_type = ceres::DENSE_QR; break;
  }

  so.max_num_iterations = 1;  // one Gauss-Newton step per reweighting pass: exact for the linear model
  so.function_tolerance = kFunctionTolerance;
  so.gradient_tolerance = kGradientTolerance;
  so.parameter_tolerance = kParameterTolerance;
  so.initial_trust_region_radius = kGaussNewtonTrustRadius;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  std::string why;
  if (!so.IsValid(&why)) throw std::invalid_argument("mhe: Ceres options rejected: " + why);

  reset(Eigen::VectorXd());
}

MovingHorizonEstimator::~MovingHorizonEstimator() = default;

void MovingHorizonEstimator::reset(const Eigen::VectorXd& guess) {
  if (guess.size() != 0 && guess.size() != model_.n())
    throw std::invalid_argument("mhe reset: guess has " + std::to_string(guess.size()) + " entries, the reduced state " +
                                std::to_string(model_.n()));
  prior_mean_ = guess.size() ? guess : Eigen::VectorXd::Zero(model_.n());
  prior_cov_ = model_.P0;
  prior_filtered_cov_ = model_.P0;
  steady_ = false;
  set_arrival_weight();
  count_ = 0;
  frames_ = 0;
  new_frames_ = 0;
  solved_once_ = false;
  xt_ = Eigen::VectorXd::Zero(2 * model_.truncated_modes());
  solver_->problem.reset();
  built_for_count_ = -1;
}

void MovingHorizonEstimator::add_frame(const Frame& frame) {
  check_frame(model_, frame);
  const int ns = model_.n_sensors();
  const auto N = options_.window;
  if (count_ == N) {
    // Frame 0 leaves the window: its reading updates the prior (robust Kalman update), then the prior is
    // predicted to the new first frame with the input of interval 0 -> 1.
    // The reading counts with the robust weights the last solve gave it (a spike: ~0), so the prior
    // follows the MHE's own treatment of the frame rather than a separately clipped filter.
    Eigen::VectorXd innovation = y_[0] - model_.C * prior_mean_;
    for (int i = 0; i < ns; ++i)
      if (!valid_[0][static_cast<size_t>(i)]) innovation(i) = 0.0;
    const bool all_weights_one = (weight_[0].array() >= 1.0 - 1e-12 ||
                                  Eigen::Map<const Eigen::Array<char, Eigen::Dynamic, 1>>(valid_[0].data(), ns) == 0).all();
    if (steady_ && all_weights_one) {
      prior_mean_ = model_.Ad * (prior_mean_ + gain_.K * innovation) + model_.Bd * u_[1];
    } else {
      const MeasurementUpdate update =
          measurement_update(model_, steady_ ? gain_.P : prior_cov_, valid_[0], &weight_[0]);
      prior_mean_ = model_.Ad * (prior_mean_ + update.K * innovation) + model_.Bd * u_[1];
      if (!steady_) {
        prior_filtered_cov_ = update.Pf;
        prior_cov_ = predict_covariance(model_, update.Pf);
        if (reached_steady_state(gain_, prior_cov_)) {
          steady_ = true;
          prior_cov_ = gain_.P;
        }
        set_arrival_weight();
      }
    }
    for (int j = 0; j + 1 < N; ++j) {
      x_[static_cast<size_t>(j)] = x_[static_cast<size_t>(j + 1)];  // copy: parameter blocks keep their storage
      std::swap(y_[static_cast<size_t>(j)], y_[static_cast<size_t>(j + 1)]);
      std::swap(y_white_[static_cast<size_t>(j)], y_white_[static_cast<size_t>(j + 1)]);
      std::swap(valid_[static_cast<size_t>(j)], valid_[static_cast<size_t>(j + 1)]);
      std::swap(weight_[static_cast<size_t>(j)], weight_[static_cast<size_t>(j + 1)]);
      std::swap(u_[static_cast<size_t>(j)], u_[static_cast<size_t>(j + 1)]);
    }
    --count_;
  }
  const auto k = static_cast<size_t>(count_);
  // The first frame after reset() with the first-frame estimate (EstimationModel::estimate_first_frame): its
  // readings give the prior of x_0 (mean and covariance) and the truncated modes' state, and are not used again
  // (the frame enters the window with no valid reading, so neither the solve nor the arrival update counts it).
  const bool first_frame_estimate = frames_ == 0 && model_.has_first_frame();
  if (first_frame_estimate) {
    const EstimationModel::FirstFrameEstimate ff =
        model_.estimate_first_frame(frame.y, valid_mask(model_, frame), prior_mean_);
    prior_mean_ = ff.x;
    prior_cov_ = ff.P;
    prior_filtered_cov_ = ff.P;
    set_arrival_weight();
    xt_ = ff.xt;
  }
  y_[k] = frame.y;
  if (model_.truncated_modes()) {
    if (frames_ > 0) model_.step_truncated(xt_, frame.u_N);  // the first frame's input is ignored (its prior)
    y_[k] -= model_.truncated_output(xt_);
  }
  u_[k] = frame.u_N;
  for (int i = 0; i < ns; ++i) {
    const bool ok = frame_valid(frame, i) && !first_frame_estimate;
    valid_[k][static_cast<size_t>(i)] = ok ? 1 : 0;
    weight_[k](i) = ok ? 1.0 : 0.0;
    y_white_[k](i) = ok ? y_[k](i) / model_.noise_std(i) : 0.0;
    if (!ok) y_[k](i) = 0.0;
  }
  // Warm start of the new state: the model's prediction from the previous one.
  if (count_ == 0) x_[k] = prior_mean_;
  else x_[k] = model_.Ad * x_[k - 1] + model_.Bd * frame.u_N;
  // Warm start of its weights: a reading far beyond what the prediction error explains (kOutlierGate loss
  // scales) gets its robust weight at the predicted state at once, so a spike in the newest frame is
  // down-weighted from the first pass on; the others start at 1 (the prediction over several frames is less
  // accurate than the solve, and weighting it would cost a pass on every solve). Only once a solve has
  // given the prediction a good start.
  if (solved_once_ && solver_->loss) {
    for (int i = 0; i < ns; ++i) {
      if (!valid_[k][static_cast<size_t>(i)]) continue;
      const double r = y_white_[k](i) - c_white_.row(i).dot(x_[k]);
      if (std::abs(r) < kOutlierGate * options_.loss_scale) continue;
      double rho[3];
      solver_->loss->Evaluate(r * r, rho);
      weight_[k](i) = std::sqrt(std::max(rho[1], 0.0));
    }
  }
  ++count_;
  ++frames_;
  ++new_frames_;
}

void MovingHorizonEstimator::set_arrival_weight() {
  Eigen::LLT<Eigen::MatrixXd> llt(prior_cov_);
  if (llt.info() != Eigen::Success)
    throw std::runtime_error("mhe: the arrival covariance is not positive definite (initial uncertainty too small?)");
  arrival_sqrt_info_ = llt.matrixL().solve(Eigen::MatrixXd::Identity(model_.n(), model_.n()));
}

void MovingHorizonEstimator::build_problem() {
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  auto& costs = solver_->costs;
  solver_->problem = std::make_unique<ceres::Problem>(po);
  ceres::Problem& problem = *solver_->problem;
  costs.clear();
  for (int j = 0; j < count_; ++j) problem.AddParameterBlock(x_[static_cast<size_t>(j)].data(), model_.n());
  costs.push_back(std::make_unique<ArrivalCost>(*this));
  problem.AddResidualBlock(costs.back().get(), nullptr, x_[0].data());
  for (int j = 0; j + 1 < count_; ++j) {
    costs.push_back(std::make_unique<DynamicsCost>(*this, j));
    problem.AddResidualBlock(costs.back().get(), nullptr, x_[static_cast<size_t>(j)].data(),
                               x_[static_cast<size_t>(j + 1)].data());
  }
  for (int j = 0; j < count_; ++j) {
    costs.push_back(std::make_unique<MeasurementCost>(*this, j));
    problem.AddResidualBlock(costs.back().get(), nullptr, x_[static_cast<size_t>(j)].data());
  }
  built_for_count_ = count_;
}

Estimate MovingHorizonEstimator::estimate() {
  Estimate e;
  e.frames = frames_;
  e.std_dev = steady_ ? std_dev_full_ : model_.full_std_dev(prior_filtered_cov_);
  if (count_ == 0) {
    e.x_reduced = prior_mean_;
    e.x_full = model_.to_full(prior_mean_) + model_.truncated_full(xt_);
    e.loads = model_.loads(prior_mean_);
    return e;
  }
  const auto t0 = std::chrono::steady_clock::now();
  if (built_for_count_ != count_) build_problem();
  // Iteratively reweighted least squares: each pass is one Gauss-Newton step of the weighted problem (exact:
  // the model is linear), then every reading's weight becomes sqrt(rho'(r^2)) of the Ceres loss at its new
  // whitened residual r. The fixed point is a stationary point of the robust cost (the minimiser for the
  // convex Huber loss); warm-started weights and states make two or three passes the rule.
  last_solve_ = MheSolveInfo{};
  solved_once_ = true;
  const int ns = model_.n_sensors();
  for (int pass = 0; pass < options_.max_iterations; ++pass) {
    ceres::Solve(solver_->options, solver_->problem.get(), &solver_->summary);
    const auto& summary = solver_->summary;
    if (pass == 0) last_solve_.initial_cost = summary.initial_cost;
    last_solve_.final_cost = summary.final_cost;
    last_solve_.usable = summary.IsSolutionUsable();
    last_solve_.report = summary.BriefReport();
    ++last_solve_.iterations;
    if (!solver_->loss) break;  // plain least squares: one step is the solution
    double change = 0.0;
    for (int j = 0; j < count_; ++j) {
      const auto jj = static_cast<size_t>(j);
      for (int i = 0; i < ns; ++i) {
        if (!valid_[jj][static_cast<size_t>(i)]) continue;
        const double r = y_white_[jj](i) - c_white_.row(i).dot(x_[jj]);
        double rho[3];
        solver_->loss->Evaluate(r * r, rho);
        const double w = std::sqrt(std::max(rho[1], 0.0));
        change = std::max(change, std::abs(w - weight_[jj](i)));
        weight_[jj](i) = w;
      }
    }
    if (change < options_.weight_tolerance) break;
  }
  e.solve_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
  e.iterations = last_solve_.iterations;
  const auto last = static_cast<size_t>(count_ - 1);
  e.x_reduced = x_[last];
  e.x_full = model_.to_full(e.x_reduced) + model_.truncated_full(xt_);
  e.loads = model_.loads(e.x_reduced);
  double sum = 0.0;
  int valid = 0;
  for (int i = 0; i < model_.n_sensors(); ++i) {
    if (!valid_[last][static_cast<size_t>(i)]) continue;
    const double r = y_white_[last](i) - c_white_.row(i).dot(e.x_reduced);
    sum += r * r;
    ++valid;
  }
  e.residual = valid ? std::sqrt(sum / valid) : 0.0;
  // Outliers among the readings that are new since the previous estimate (each frame is counted once).
  if (solver_->loss) {
    for (int j = std::max(0, count_ - new_frames_); j < count_; ++j) {
      const auto jj = static_cast<size_t>(j);
      for (int i = 0; i < ns; ++i) {
        if (!valid_[jj][static_cast<size_t>(i)] || weight_[jj](i) >= kOutlierWeight) continue;
        ++e.outliers;
        const double r = std::abs(y_white_[jj](i) - c_white_.row(i).dot(x_[jj]));
        if (r > e.worst_outlier_sigma) {
          e.worst_outlier_sigma = r;
          e.worst_outlier_sensor = i;
        }
      }
    }
  }
  new_frames_ = 0;
  return e;
}

std::unique_ptr<StateEstimator> make_estimator(const std::string& method, const EstimationModel& model,
                                               const MheOptions& mhe_options) {
  if (method == "kf") return std::make_unique<SteadyStateKalmanFilter>(model);
  if (method == "mhe") return std::make_unique<MovingHorizonEstimator>(model, mhe_options);
  throw std::invalid_argument("estimator method '" + method + "' is unknown; use kf or mhe");
}

}  // namespace hil::estimator
