// The steady-state Kalman gain (estimator/state_estimator.hpp) and the frame checks both estimators share.
#include <cmath>
#include <stdexcept>
#include <string>

#include "estimator/state_estimator.hpp"

namespace hil::estimator {

namespace {

constexpr int kMaxDoublingSteps = 100;
constexpr double kDoublingTolerance = 1e-13;   // relative change of the iterate
constexpr double kRiccatiTolerance = 1e-8;     // accepted relative residual of the solution
constexpr int kMaxPolishSteps = 50;            // plain Riccati steps if the doubling result needs them

// One step of the prediction Riccati recursion P -> Ad (P - P C^T S^-1 C P) Ad^T + Qd.
Eigen::MatrixXd riccati_step(const EstimationModel& m, const Eigen::MatrixXd& P, const Eigen::MatrixXd& R) {
  const Eigen::MatrixXd S = m.C * P * m.C.transpose() + R;
  const Eigen::MatrixXd PCt = P * m.C.transpose();
  const Eigen::MatrixXd Pf = P - PCt * S.ldlt().solve(PCt.transpose());
  Eigen::MatrixXd next = m.Ad * Pf * m.Ad.transpose() + m.Qd;
  return 0.5 * (next + next.transpose());
}

// max |Riccati(P) - P|_ij / sqrt(P_ii P_jj): relative to each entry's own scale.
double relative_residual(const EstimationModel& m, const Eigen::MatrixXd& P, const Eigen::MatrixXd& R) {
  const Eigen::VectorXd s = P.diagonal().cwiseAbs().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  return (s.asDiagonal() * (riccati_step(m, P, R) - P) * s.asDiagonal()).cwiseAbs().maxCoeff();
}

}  // namespace

SteadyStateGain steady_state_gain(const EstimationModel& m) {
  const Eigen::Index n = m.n();
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  const Eigen::VectorXd r_inv = m.noise_std.array().square().inverse();
  const Eigen::MatrixXd R = m.noise_std.array().square().matrix().asDiagonal();

  // Structure-preserving doubling for X = A^T X (I + G X)^-1 A + H with A = Ad^T, G = C^T R^-1 C, H = Qd
  // (the filter Riccati equation written in control form).
  Eigen::MatrixXd A = m.Ad.transpose();
  Eigen::MatrixXd G = m.C.transpose() * r_inv.asDiagonal() * m.C;
  Eigen::MatrixXd H = m.Qd;
  SteadyStateGain out;
  for (int k = 0; k < kMaxDoublingSteps; ++k) {
    Eigen::PartialPivLU<Eigen::MatrixXd> W(I + G * H);
    const Eigen::MatrixXd WiA = W.solve(A);
    const Eigen::MatrixXd WiG = W.solve(G);
    Eigen::MatrixXd H_next = H + A.transpose() * H * WiA;
    Eigen::MatrixXd G_next = G + A * WiG * A.transpose();
    A = A * WiA;
    H_next = 0.5 * (H_next + H_next.transpose());
    G_next = 0.5 * (G_next + G_next.transpose());
    const double change = (H_next - H).cwiseAbs().maxCoeff() / std::max(H_next.cwiseAbs().maxCoeff(), 1e-300);
    H = H_next;
    G = G_next;
    out.doubling_steps = k + 1;
    if (change < kDoublingTolerance) break;
  }
  Eigen::MatrixXd P = H;
  double residual = relative_residual(m, P, R);
  for (int k = 0; k < kMaxPolishSteps && (!(residual < kRiccatiTolerance)); ++k) {
    P = riccati_step(m, P, R);
    residual = relative_residual(m, P, R);
  }
  if (!(residual < kRiccatiTolerance) || !P.allFinite())
    throw std::runtime_error("steady-state Kalman gain of '" + m.name + "': the Riccati equation did not converge "
                             "(relative residual " + std::to_string(residual) +
                             "); is the model detectable from its sensors?");
  out.P = P;
  out.riccati_residual = residual;
  const Eigen::MatrixXd S = m.C * P * m.C.transpose() + R;
  out.K = S.ldlt().solve(m.C * P).transpose();
  Eigen::MatrixXd Pf = (I - out.K * m.C) * P;
  out.Pf = 0.5 * (Pf + Pf.transpose());
  out.innovation_std = S.diagonal().cwiseSqrt();
  return out;
}

MeasurementUpdate measurement_update(const EstimationModel& m, const Eigen::MatrixXd& P, const std::vector<char>& valid,
                                     const Eigen::VectorXd* weights) {
  constexpr double kMinWeight = 1e-6;  // below this a reading is ignored
  const int n = m.n();
  const int ns = m.n_sensors();
  std::vector<int> rows;
  for (int i = 0; i < ns; ++i)
    if (valid[static_cast<size_t>(i)] && (!weights || (*weights)(i) > kMinWeight)) rows.push_back(i);
  MeasurementUpdate u;
  u.K = Eigen::MatrixXd::Zero(n, ns);
  u.innovation_std = Eigen::VectorXd::Zero(ns);
  if (rows.empty()) {
    u.Pf = P;
    return u;
  }
  const int nv = static_cast<int>(rows.size());
  Eigen::MatrixXd Cv(nv, n);
  Eigen::VectorXd rv(nv);
  for (int k = 0; k < nv; ++k) {
    Cv.row(k) = m.C.row(rows[static_cast<size_t>(k)]);
    const int i = rows[static_cast<size_t>(k)];
    const double w = weights ? (*weights)(i) : 1.0;
    rv(k) = m.noise_std(i) * m.noise_std(i) / (w * w);
  }
  const Eigen::MatrixXd PCt = P * Cv.transpose();
  Eigen::MatrixXd S = Cv * PCt;
  S.diagonal() += rv;
  const Eigen::MatrixXd Kv = S.ldlt().solve(PCt.transpose()).transpose();
  const Eigen::MatrixXd IKC = Eigen::MatrixXd::Identity(n, n) - Kv * Cv;
  Eigen::MatrixXd Pf = IKC * P * IKC.transpose() + Kv * rv.asDiagonal() * Kv.transpose();
  u.Pf = 0.5 * (Pf + Pf.transpose());
  for (int k = 0; k < nv; ++k) {
    u.K.col(rows[static_cast<size_t>(k)]) = Kv.col(k);
    u.innovation_std(rows[static_cast<size_t>(k)]) = std::sqrt(S(k, k));
  }
  return u;
}

Eigen::MatrixXd predict_covariance(const EstimationModel& m, const Eigen::MatrixXd& Pf) {
  Eigen::MatrixXd P = m.Ad * Pf * m.Ad.transpose() + m.Qd;
  return 0.5 * (P + P.transpose());
}

bool reached_steady_state(const SteadyStateGain& g, const Eigen::MatrixXd& P) {
  const Eigen::VectorXd s = g.P.diagonal().cwiseSqrt().cwiseInverse();
  return (s.asDiagonal() * (P - g.P) * s.asDiagonal()).cwiseAbs().maxCoeff() < kSteadyStateTolerance;
}

std::vector<char> valid_mask(const EstimationModel& m, const Frame& f) {
  std::vector<char> v(static_cast<size_t>(m.n_sensors()), 1);
  for (int i = 0; i < m.n_sensors(); ++i) v[static_cast<size_t>(i)] = frame_valid(f, i) ? 1 : 0;
  return v;
}

void check_frame(const EstimationModel& m, const Frame& f) {
  if (f.y.size() != m.n_sensors())
    throw std::invalid_argument("estimator frame: " + std::to_string(f.y.size()) + " sensor values, the model '" +
                                m.name + "' has " + std::to_string(m.n_sensors()) + " sensors");
  if (!f.valid.empty() && static_cast<int>(f.valid.size()) != m.n_sensors())
    throw std::invalid_argument("estimator frame: " + std::to_string(f.valid.size()) + " valid flags for " +
                                std::to_string(m.n_sensors()) + " sensors");
  if (f.u_N.size() != m.n_inputs())
    throw std::invalid_argument("estimator frame: " + std::to_string(f.u_N.size()) + " forces, the model has " +
                                std::to_string(m.n_inputs()) + " actuators");
  if (!f.u_N.allFinite()) throw std::invalid_argument("estimator frame: a force is not finite");
  for (int i = 0; i < m.n_sensors(); ++i)
    if (frame_valid(f, i) && !std::isfinite(f.y(i)))
      throw std::invalid_argument("estimator frame: sensor '" + m.sensor_names[static_cast<size_t>(i)] +
                                  "' is marked valid but is not finite");
}

}  // namespace hil::estimator
