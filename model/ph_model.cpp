#include "model/ph_model.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace hil::model {

namespace {
void require_symmetric(const Eigen::MatrixXd& X, const char* name) {
  if (X.rows() != X.cols()) throw std::invalid_argument(std::string(name) + " is not square");
  const double scale = std::max(1.0, X.cwiseAbs().maxCoeff());
  if ((X - X.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale)
    throw std::invalid_argument(std::string(name) + " is not symmetric");
}
}  // namespace

PhModel make_ph_model(const Eigen::MatrixXd& M, const Eigen::MatrixXd& D, const Eigen::MatrixXd& K,
                      const Eigen::MatrixXd& Fu) {
  require_symmetric(M, "M");
  require_symmetric(D, "D");
  require_symmetric(K, "K");
  const Eigen::Index n = M.rows();
  if (D.rows() != n || K.rows() != n) throw std::invalid_argument("M, D and K must have the same size");
  if (Fu.rows() != n) throw std::invalid_argument("F_u must have as many rows as M (" + std::to_string(n) + ")");
  Eigen::LLT<Eigen::MatrixXd> llt(M);
  if (llt.info() != Eigen::Success) throw std::invalid_argument("M is not positive definite");

  PhModel model;
  model.M = M;
  model.D = D;
  model.K = K;
  model.Fu = Fu;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  model.J = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  model.J.block(0, n, n, n) = -I;
  model.J.block(n, 0, n, n) = I;
  model.R = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  model.R.topLeftCorner(n, n) = D;
  model.Q = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  Eigen::MatrixXd Minv = llt.solve(I);
  model.Q.topLeftCorner(n, n) = 0.5 * (Minv + Minv.transpose());
  model.Q.bottomRightCorner(n, n) = K;
  model.B = Eigen::MatrixXd::Zero(2 * n, Fu.cols());
  model.B.topRows(n) = Fu;
  model.C = Eigen::MatrixXd::Zero(0, 2 * n);
  model.x0 = Eigen::VectorXd::Zero(2 * n);
  model.u_max = Eigen::VectorXd::Constant(Fu.cols(), std::numeric_limits<double>::infinity());
  return model;
}

double hamiltonian(const PhModel& model, const Eigen::VectorXd& x) { return 0.5 * x.dot(model.Q * x); }

Eigen::VectorXd output(const PhModel& model, const Eigen::VectorXd& x) { return model.B.transpose() * (model.Q * x); }

double supplied_power(const PhModel& model, const Eigen::VectorXd& x, const Eigen::VectorXd& u) {
  return u.dot(output(model, x));
}

double dissipated_power(const PhModel& model, const Eigen::VectorXd& x) {
  const Eigen::VectorXd e = model.Q * x;  // co-energy
  return e.dot(model.R * e);              // = |R^1/2 Q x|^2 since R is symmetric psd
}

MidpointDiscretisation discretise_midpoint(const PhModel& model, double h) {
  if (!(h > 0.0) || !std::isfinite(h)) throw std::invalid_argument("midpoint step h must be positive and finite");
  const Eigen::MatrixXd A = model.A();
  const Eigen::Index n = A.rows();
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(I - 0.5 * h * A);
  MidpointDiscretisation d;
  d.h = h;
  d.Ad = lu.solve(I + 0.5 * h * A);
  d.Bd = lu.solve(h * model.B);
  return d;
}

StepEnergy midpoint_step_energy(const PhModel& model, double h, const Eigen::VectorXd& x_k,
                                const Eigen::VectorXd& x_k1, const Eigen::VectorXd& u_k) {
  const Eigen::VectorXd x_mid = 0.5 * (x_k + x_k1);
  return {h * supplied_power(model, x_mid, u_k), h * dissipated_power(model, x_mid)};
}

}  // namespace hil::model
