#include "model/reduction.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

namespace hil::model {

namespace {
// Relative size below which a direction of the enlarged (static-correction) basis counts as dependent.
constexpr double kDependentDirection = 1e-12;  // Gram eigenvalue of M-normalised shapes: relative norm 1e-6

void require_second_order(const PhModel& model) {
  if (model.M.size() == 0 || model.K.size() == 0)
    throw std::invalid_argument(
        "modal reduction needs M and K; this model has only J, R, Q (an imported general pH model)");
}
}  // namespace

Eigen::VectorXd ModalBasis::frequencies_hz() const { return omega_rad_s / (2.0 * std::numbers::pi); }

ModalBasis modal_analysis(const PhModel& model) {
  require_second_order(model);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(model.K, model.M, Eigen::ComputeEigenvectors | Eigen::Ax_lBx);
  if (es.info() != Eigen::Success) throw std::runtime_error("modal analysis: the eigen solver did not converge");
  ModalBasis b;
  b.omega_rad_s = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  b.Phi = es.eigenvectors();  // M-normalised by the solver
  return b;
}

Eigen::VectorXd natural_frequencies_hz(const PhModel& model, int count) {
  const Eigen::VectorXd f = modal_analysis(model).frequencies_hz();
  if (count < 0 || count >= f.size()) return f;
  return f.head(count);
}

ReducedModel reduce_modal(const PhModel& model, const ReductionOptions& options) {
  require_second_order(model);
  if (options.n_modes < 0 || options.max_frequency_hz < 0.0)
    throw std::invalid_argument("reduction options: n_modes and max_frequency_hz must not be negative");
  const int n = model.n_dof();
  const ModalBasis modes = modal_analysis(model);
  const Eigen::VectorXd f_hz = modes.frequencies_hz();
  int r = n;
  if (options.max_frequency_hz > 0.0) {
    r = 0;
    while (r < n && f_hz(r) <= options.max_frequency_hz) ++r;
  }
  if (options.n_modes > 0) r = std::min(r, options.n_modes);
  if (r == 0)
    throw std::invalid_argument("reduction keeps no mode: the lowest natural frequency is " + std::to_string(f_hz(0)) +
                                " Hz; raise max_frequency_hz or set n_modes");

  ReducedModel out;
  Eigen::MatrixXd Phi = modes.Phi.leftCols(r);
  out.n_modes = r;
  if (options.static_correction && r < n) {
    // Enlarge the basis by the static shapes and the initial state's shapes, M-orthogonalise against the
    // kept modes, drop dependent directions, and re-diagonalise (Rayleigh-Ritz).
    Eigen::LLT<Eigen::MatrixXd> K_llt(model.K);
    if (K_llt.info() != Eigen::Success)
      throw std::invalid_argument("static correction needs a positive definite K (a supported structure)");
    Eigen::MatrixXd extra(n, model.Fu.cols() + 2);
    extra.leftCols(model.Fu.cols()) = K_llt.solve(model.Fu);
    extra.col(model.Fu.cols()) = model.x0.tail(n);
    extra.col(model.Fu.cols() + 1) = model.Q.topLeftCorner(n, n) * model.x0.head(n);
    // Normalise each shape (M-norm), orthogonalise against the kept modes twice (classical Gram-Schmidt
    // loses orthogonality once), drop shapes already in their span, then an M-orthonormal basis of the
    // rest from the eigen-decomposition of its Gram matrix.
    for (Eigen::Index j = 0; j < extra.cols(); ++j) {
      const double nj = std::sqrt(std::max(extra.col(j).dot(model.M * extra.col(j)), 0.0));
      if (nj > 0.0) extra.col(j) /= nj;
    }
    for (int pass = 0; pass < 2; ++pass) extra -= Phi * (Phi.transpose() * (model.M * extra));
    const Eigen::MatrixXd G = extra.transpose() * model.M * extra;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> gs(0.5 * (G + G.transpose()));
    std::vector<int> keep;
    for (int i = 0; i < G.rows(); ++i)
      if (gs.eigenvalues()(i) > kDependentDirection) keep.push_back(i);
    const int k = static_cast<int>(keep.size());
    if (k > 0) {
      Eigen::MatrixXd S(n, k);
      for (int j = 0; j < k; ++j)
        S.col(j) = extra * gs.eigenvectors().col(keep[static_cast<std::size_t>(j)]) /
                   std::sqrt(gs.eigenvalues()(keep[static_cast<std::size_t>(j)]));
      S -= Phi * (Phi.transpose() * (model.M * S));
      Eigen::MatrixXd T(n, r + k);
      T << Phi, S;
      // Restore exact M-orthonormality of the enlarged basis: T <- T L^-T with L L^T = T^T M T.
      const Eigen::MatrixXd TMT = T.transpose() * model.M * T;
      Eigen::LLT<Eigen::MatrixXd> gram(0.5 * (TMT + TMT.transpose()));
      if (gram.info() != Eigen::Success) throw std::runtime_error("static correction: the enlarged basis is degenerate");
      T = gram.matrixU().solve<Eigen::OnTheRight>(T);
      Eigen::MatrixXd TKT = T.transpose() * model.K * T;
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ks(0.5 * (TKT + TKT.transpose()));
      Phi = T * ks.eigenvectors();
      out.n_static = k;
    }
  }
  const int rr = static_cast<int>(Phi.cols());
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(rr, rr);
  Eigen::MatrixXd Kr = Phi.transpose() * model.K * Phi;
  Eigen::MatrixXd Dr = Phi.transpose() * model.D * Phi;
  Kr = 0.5 * (Kr + Kr.transpose());
  Dr = 0.5 * (Dr + Dr.transpose());
  out.model = make_ph_model(I, Dr, Kr, Phi.transpose() * model.Fu);
  out.model.name = model.name + " (modal, " + std::to_string(rr) + " shapes)";
  out.model.nodes = model.nodes;
  out.model.actuators = model.actuators;
  out.model.sensors = model.sensors;
  out.model.u_max = model.u_max;
  out.model.mass_kg = model.mass_kg;

  const Eigen::MatrixXd MPhi = model.M * Phi;
  out.V = Eigen::MatrixXd::Zero(2 * n, 2 * rr);
  out.V.topLeftCorner(n, rr) = MPhi;
  out.V.bottomRightCorner(n, rr) = Phi;
  out.W = Eigen::MatrixXd::Zero(2 * n, 2 * rr);
  out.W.topLeftCorner(n, rr) = Phi;
  out.W.bottomRightCorner(n, rr) = MPhi;
  out.model.C = model.C.rows() > 0 ? Eigen::MatrixXd(model.C * out.V) : Eigen::MatrixXd::Zero(0, 2 * rr);
  out.model.x0 = out.W.transpose() * model.x0;
  out.Phi = Phi;
  out.frequencies_hz = Kr.diagonal().cwiseMax(0.0).cwiseSqrt() / (2.0 * std::numbers::pi);
  return out;
}

}  // namespace hil::model
