#include "mpc/ocp.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

namespace hil::mpc {

namespace {

// Symmetric square-root factor L^T with L^T L = S for a symmetric positive semidefinite S (eigen-based, so a
// semidefinite block is fine).
Eigen::MatrixXd psd_factor(const Eigen::MatrixXd& S) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (S + S.transpose()));
  const Eigen::VectorXd lambda = es.eigenvalues().cwiseMax(0.0);
  return lambda.cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
}

// The same factor without the rows of (numerically) zero eigenvalues: rank x n.
Eigen::MatrixXd psd_factor_trimmed(const Eigen::MatrixXd& S) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (S + S.transpose()));
  const Eigen::VectorXd lambda = es.eigenvalues();
  const double tol = 1e-12 * std::max(1e-300, lambda.cwiseAbs().maxCoeff());
  std::vector<int> keep;
  for (int i = 0; i < lambda.size(); ++i)
    if (lambda[i] > tol) keep.push_back(i);
  Eigen::MatrixXd F(static_cast<int>(keep.size()), S.cols());
  for (size_t r = 0; r < keep.size(); ++r)
    F.row(static_cast<int>(r)) = std::sqrt(lambda[keep[r]]) * es.eigenvectors().col(keep[r]).transpose();
  return F;
}

// Below this reciprocal condition number of H the explicit inverse is not trusted (and not prepared).
constexpr double kExplicitMinRcond = 1e-13;
// Block size of the triangular inverse in the explicit form.
constexpr Eigen::Index kInverseBlock = 128;

}  // namespace

ModalOcp::ModalOcp(const hil::model::PhModel& model, const OcpSpec& spec) : spec_(spec) {
  const int n = model.n_dof();
  const int m = model.n_inputs();
  if (n == 0 || m == 0) throw std::invalid_argument("ModalOcp: the model has no DOFs or no inputs");
  if (!(spec.h_s > 0.0) || !std::isfinite(spec.h_s) || spec.n_steps < 1)
    throw std::invalid_argument("ModalOcp: h_s must be positive and n_steps >= 1 (got h_s = " +
                                std::to_string(spec.h_s) + ", n_steps = " + std::to_string(spec.n_steps) + ")");
  u_max_ = model.u_max;
  for (int i = 0; i < m; ++i)
    if (!(u_max_[i] > 0.0) || !std::isfinite(u_max_[i]))
      throw std::invalid_argument("ModalOcp: u_max of input " + std::to_string(i) +
                                  " must be positive and finite: set the actuators' force_max_N in the building file");
  if (spec.cost == ControlCost::kQuadratic && !(spec.mu > 0.0))
    throw std::invalid_argument("ModalOcp: the quadratic cost needs mu > 0");

  // Modal basis: K v = w^2 M v, V^T M V = I.
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(model.K, model.M, Eigen::ComputeEigenvectors | Eigen::Ax_lBx);
  if (ges.info() != Eigen::Success) throw std::invalid_argument("ModalOcp: generalised eigenproblem K v = w^2 M v failed");
  V_ = ges.eigenvectors();
  omega2_ = ges.eigenvalues().cwiseMax(0.0);
  VtM_ = V_.transpose() * model.M;
  const Eigen::MatrixXd Dm = V_.transpose() * model.D * V_;
  damping_ = Dm.diagonal();
  const double off = (Dm - Eigen::MatrixXd(damping_.asDiagonal())).cwiseAbs().maxCoeff();
  if (off > kModalDampingTolerance * std::max(1.0, damping_.cwiseAbs().maxCoeff()))
    throw std::invalid_argument("ModalOcp: D is not diagonal in the modal basis of (K, M) (largest off-diagonal " +
                                std::to_string(off) + "): the modal solver needs Rayleigh (classical) damping "
                                "D = a M + b K; use the Ipopt reference for other damping models");
  phi_s_ = V_.transpose() * model.Fu * u_max_.asDiagonal();

  // 2x2 midpoint step per mode on z = (a, b) = (eta_dot, eta): A_i = [[-d, -w^2], [1, 0]], forcing e1 w.
  const double h = spec.h_s;
  const Eigen::ArrayXd d = damping_.array(), w2 = omega2_.array();
  const Eigen::ArrayXd det = (1.0 + 0.5 * h * d) + 0.25 * h * h * w2;
  c11_ = 1.0 / det;
  c12_ = -0.5 * h * w2 / det;
  c21_ = 0.5 * h / det;
  c22_ = (1.0 + 0.5 * h * d) / det;
  cm1_ = 0.5 * h * c11_;
  cm2_ = 0.5 * h * c21_;

  // Actuator force lag: a_i = exp(-h / tau_i); all zero (ideal) keeps the paper's problem and its code.
  const auto& taus = spec.actuator_time_constants_s;
  if (!taus.empty() && taus.size() != static_cast<size_t>(m))
    throw std::invalid_argument("ModalOcp: " + std::to_string(taus.size()) + " actuator time constants for " +
                                std::to_string(m) + " inputs (give none, or one per input)");
  lag_a_ = Eigen::VectorXd::Zero(m);
  for (size_t i = 0; i < taus.size(); ++i) {
    if (!(taus[i] >= 0.0) || !std::isfinite(taus[i]))
      throw std::invalid_argument("ModalOcp: the time constant of input " + std::to_string(i) +
                                  " must be finite and >= 0 s (got " + std::to_string(taus[i]) + ")");
    if (taus[i] > 0.0) {
      lag_a_[static_cast<Eigen::Index>(i)] = std::exp(-h / taus[i]);
      lag_ = true;
    }
  }
  lag_b_ = 1.0 - lag_a_.array();

  // Stage weights: h z^T S z at the midpoints.
  stage_a_ = Eigen::ArrayXd::Zero(n);
  stage_b_ = Eigen::ArrayXd::Zero(n);
  W_physical_ = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  const Eigen::MatrixXd Minv = model.Q.topLeftCorner(n, n);
  switch (spec.weight.kind) {
    case StateWeight::Kind::kZero:
      break;
    case StateWeight::Kind::kHamiltonian:
      stage_a_ += h;
      stage_b_ += h * w2;
      W_physical_ = model.Q;
      break;
    case StateWeight::Kind::kDofSubset: {
      const auto& S = spec.weight.dofs;
      if (S.empty()) throw std::invalid_argument("ModalOcp: the DOF-subset weight has no DOFs");
      const int s = static_cast<int>(S.size());
      Eigen::MatrixXd Mss(s, s), Kss(s, s), Vs(s, n);
      Eigen::MatrixXd E = Eigen::MatrixXd::Zero(n, s);
      for (int i = 0; i < s; ++i) {
        if (S[i] < 0 || S[i] >= n)
          throw std::invalid_argument("ModalOcp: weighted DOF " + std::to_string(S[i]) + " is out of range 0.." +
                                      std::to_string(n - 1));
        E(S[i], i) = 1.0;
        Vs.row(i) = V_.row(S[i]);
        for (int j = 0; j < s; ++j) {
          Mss(i, j) = model.M(S[i], S[j]);
          Kss(i, j) = model.K(S[i], S[j]);
        }
      }
      // qdot_S = V_S a, q_S = V_S b.
      Pa_ = std::sqrt(h) * psd_factor(Mss) * Vs;
      Pb_ = std::sqrt(h) * psd_factor(Kss) * Vs;
      W_physical_.topLeftCorner(n, n) = Minv * E * Mss * E.transpose() * Minv;
      W_physical_.bottomRightCorner(n, n) = E * Kss * E.transpose();
      break;
    }
    case StateWeight::Kind::kStateBlocks: {
      const auto& Wp = spec.weight.Wp;
      const auto& Wq = spec.weight.Wq;
      if (Wp.rows() != n || Wp.cols() != n || Wq.rows() != n || Wq.cols() != n)
        throw std::invalid_argument("ModalOcp: the state-block weight needs Wp and Wq of size " + std::to_string(n) +
                                    " x " + std::to_string(n) + " (got " + std::to_string(Wp.rows()) + " x " +
                                    std::to_string(Wp.cols()) + " and " + std::to_string(Wq.rows()) + " x " +
                                    std::to_string(Wq.cols()) + ")");
      // p = M V a, q = V b: p^T Wp p = a^T (V^T M Wp M V) a, q^T Wq q = b^T (V^T Wq V) b.
      Pa_ = std::sqrt(h) * psd_factor_trimmed(VtM_ * Wp * VtM_.transpose());
      Pb_ = std::sqrt(h) * psd_factor_trimmed(V_.transpose() * Wq * V_);
      // The low-rank path needs both factors with the same number of rows.
      const Eigen::Index r = std::max(Pa_.rows(), Pb_.rows());
      Pa_.conservativeResizeLike(Eigen::MatrixXd::Zero(r, n));
      Pb_.conservativeResizeLike(Eigen::MatrixXd::Zero(r, n));
      W_physical_.topLeftCorner(n, n) = 0.5 * (Wp + Wp.transpose());
      W_physical_.bottomRightCorner(n, n) = 0.5 * (Wq + Wq.transpose());
      break;
    }
  }
  // Smoothing terms (header's prose).
  if (spec.supply_form == SupplyForm::kDifference) {
    if (spec.cost != ControlCost::kSuppliedEnergy)
      throw std::invalid_argument("ModalOcp: the difference representation is a form of the supplied-energy cost");
    grid_dissipation_ = true;
    grid_a_ = h * d;  // h |R^1/2 Q x_k|^2 = h sum d_i a_i^2 at the grid points
  }
  if (!(spec.input_rate_weight_J >= 0.0) || !std::isfinite(spec.input_rate_weight_J))
    throw std::invalid_argument("ModalOcp: the input-rate weight must be finite and >= 0 J (got " +
                                std::to_string(spec.input_rate_weight_J) + ")");
  rate_weight_ = spec.input_rate_weight_J;
  if (!(spec.input_acceleration_weight_J >= 0.0) || !std::isfinite(spec.input_acceleration_weight_J))
    throw std::invalid_argument("ModalOcp: the input-acceleration weight must be finite and >= 0 J (got " +
                                std::to_string(spec.input_acceleration_weight_J) + ")");
  accel_weight_ = spec.input_acceleration_weight_J;
  if (spec.cost == ControlCost::kSuppliedEnergy) {
    terminal_energy_ = true;
    if (!grid_dissipation_) stage_a_ += h * d;  // |R^1/2 Q x|^2 = qdot^T D qdot = sum d_i a_i^2
  } else {
    input_scale_ = spec.mu * h * u_max_.array().square();
  }

  // Diagonal Hessian blocks. A unit modal force w at step k gives, at lag j, z_mid = r_j with
  // r_0 = c, z_{k+1} = 2 c, and z_mid_{j} = C z_{k+j}, z_{k+j+1} = 2 z_mid - z_{k+j}. The Hessian block for
  // L = N - k remaining steps is 2 Phi_s^T [ sum_{j<L} stage(r_j) ] Phi_s (+ terminal) (+ input weight).
  const int N = spec.n_steps;
  diag_blocks_.assign(static_cast<size_t>(N), Eigen::MatrixXd());
  if (lag_) {
    prepare_lag_blocks();
    if (n_variables() <= spec.explicit_max_variables) prepare_explicit_form();
    return;
  }
  Eigen::ArrayXd za = Eigen::ArrayXd::Zero(n), zb = Eigen::ArrayXd::Zero(n);  // z_{k+j}
  Eigen::ArrayXd diag_sum = Eigen::ArrayXd::Zero(n);
  Eigen::ArrayXd grid_sum = Eigen::ArrayXd::Zero(n);  // difference form: the grid points z_{k+1} .. z_{k+L-1}
  Eigen::MatrixXd lowrank_sum = Eigen::MatrixXd::Zero(m, m);
  for (int j = 0; j < N; ++j) {
    Eigen::ArrayXd ra, rb;
    if (j == 0) {
      ra = cm1_;
      rb = cm2_;
    } else {
      ra = c11_ * za + c12_ * zb;
      rb = c21_ * za + c22_ * zb;
    }
    za = 2.0 * ra - za;
    zb = 2.0 * rb - zb;
    diag_sum += 2.0 * (stage_a_ * ra.square() + stage_b_ * rb.square());
    if (Pa_.size() > 0) {
      const Eigen::MatrixXd Ga = Pa_ * (ra.matrix().asDiagonal() * phi_s_);
      const Eigen::MatrixXd Gb = Pb_ * (rb.matrix().asDiagonal() * phi_s_);
      lowrank_sum.noalias() += 2.0 * (Ga.transpose() * Ga + Gb.transpose() * Gb);
    }
    // j + 1 = L remaining steps: z_{k+L} = z_N.
    Eigen::ArrayXd weights = diag_sum;
    if (grid_dissipation_) weights += grid_sum;
    if (terminal_energy_) weights += za.square() + w2 * zb.square();
    Eigen::MatrixXd blk = phi_s_.transpose() * weights.matrix().asDiagonal() * phi_s_ + lowrank_sum;
    if (input_scale_.size() > 0) blk.diagonal().array() += 2.0 * input_scale_;
    add_smoothing_to_block(j + 1, &blk);
    diag_blocks_[static_cast<size_t>(j)] = 0.5 * (blk + blk.transpose());
    if (grid_dissipation_) grid_sum += 2.0 * grid_a_ * za.square();
  }
  if (n_variables() <= spec.explicit_max_variables) prepare_explicit_form();
}

void ModalOcp::prepare_lag_blocks() {
  // As the ideal blocks above, per input: input i's unit command at step k gives the modal forcing
  // Phi_s(p, i) (1 - a_i) a_i^j at lag j, so each (mode, input) pair has its own response (ra, rb: n x m).
  const int n = n_modes(), m = n_inputs(), N = n_steps();
  const Eigen::ArrayXd w2 = omega2_.array();
  Eigen::ArrayXXd za = Eigen::ArrayXXd::Zero(n, m), zb = Eigen::ArrayXXd::Zero(n, m), ra(n, m), rb(n, m);
  Eigen::ArrayXXd g = phi_s_.array().rowwise() * lag_b_.transpose();  // forcing at lag 0
  const Eigen::ArrayXd a_row = lag_a_.array();
  Eigen::MatrixXd stage_sum = Eigen::MatrixXd::Zero(m, m);
  Eigen::MatrixXd grid_sum = Eigen::MatrixXd::Zero(m, m);  // difference form, as in the ideal blocks
  for (int j = 0; j < N; ++j) {
    ra = za.colwise() * c11_ + zb.colwise() * c12_ + g.colwise() * cm1_;
    rb = za.colwise() * c21_ + zb.colwise() * c22_ + g.colwise() * cm2_;
    za = 2.0 * ra - za;
    zb = 2.0 * rb - zb;
    stage_sum.noalias() += 2.0 * (ra.matrix().transpose() * (stage_a_.matrix().asDiagonal() * ra.matrix()) +
                                  rb.matrix().transpose() * (stage_b_.matrix().asDiagonal() * rb.matrix()));
    if (Pa_.size() > 0) {
      const Eigen::MatrixXd Ga = Pa_ * ra.matrix();
      const Eigen::MatrixXd Gb = Pb_ * rb.matrix();
      stage_sum.noalias() += 2.0 * (Ga.transpose() * Ga + Gb.transpose() * Gb);
    }
    Eigen::MatrixXd blk = stage_sum;
    if (grid_dissipation_) blk += grid_sum;
    if (terminal_energy_)
      blk.noalias() += za.matrix().transpose() * za.matrix() +
                       zb.matrix().transpose() * (w2.matrix().asDiagonal() * zb.matrix());
    if (input_scale_.size() > 0) blk.diagonal().array() += 2.0 * input_scale_;
    add_smoothing_to_block(j + 1, &blk);
    diag_blocks_[static_cast<size_t>(j)] = 0.5 * (blk + blk.transpose());
    if (grid_dissipation_)
      grid_sum.noalias() += 2.0 * za.matrix().transpose() * (grid_a_.matrix().asDiagonal() * za.matrix());
    g = g.rowwise() * a_row.transpose();
  }
}

void ModalOcp::add_smoothing_to_block(int L, Eigen::MatrixXd* blk) const {
  // rho sum |v_k - v_k-1|^2: 2 rho on the diagonal for the last step (one difference), 4 rho before it.
  if (rate_weight_ > 0.0) blk->diagonal().array() += (L == 1 ? 2.0 : 4.0) * rate_weight_;
  // rho2 sum_{k<N-1} |v_k+1 - 2 v_k + v_k-1|^2: step j = N - L enters e_j-1 (1), e_j (-2), e_j+1 (1) where
  // they exist (0 <= index <= N - 2).
  if (accel_weight_ > 0.0) {
    const int N = n_steps(), j = N - L;
    const double c = (j >= 1 && j - 1 <= N - 2 ? 1.0 : 0.0) + (j <= N - 2 ? 4.0 : 0.0) + (j + 1 <= N - 2 ? 1.0 : 0.0);
    blk->diagonal().array() += 2.0 * c * accel_weight_;
  }
}

Eigen::VectorXd ModalOcp::scaled_previous(const Eigen::VectorXd& previous_command_N) const {
  if (previous_command_N.size() == 0) return Eigen::VectorXd::Zero(n_inputs());
  if (previous_command_N.size() != n_inputs())
    throw std::invalid_argument("ModalOcp: the previous command has " + std::to_string(previous_command_N.size()) +
                                " entries, expected " + std::to_string(n_inputs()));
  return previous_command_N.cwiseQuotient(u_max_);
}

Eigen::VectorXd ModalOcp::scaled_force0(const Eigen::VectorXd& force0_N) const {
  if (force0_N.size() == 0) return Eigen::VectorXd::Zero(n_inputs());
  if (force0_N.size() != n_inputs())
    throw std::invalid_argument("ModalOcp: the initial force has " + std::to_string(force0_N.size()) +
                                " entries, expected " + std::to_string(n_inputs()));
  return force0_N.cwiseQuotient(u_max_);
}

void ModalOcp::filter_forces(const Eigen::MatrixXd& v, const Eigen::VectorXd* force0, Eigen::MatrixXd* F) const {
  const int m = n_inputs();
  F->resize(m, v.cols());
  const double* a = lag_a_.data();
  const double* b = lag_b_.data();
  for (Eigen::Index k = 0; k < v.cols(); ++k) {
    const double* prev = k > 0 ? F->col(k - 1).data() : (force0 ? force0->data() : nullptr);
    const double* vk = v.col(k).data();
    double* fk = F->col(k).data();
    for (int i = 0; i < m; ++i) fk[i] = (prev ? a[i] * prev[i] : 0.0) + b[i] * vk[i];
  }
}

Eigen::MatrixXd ModalOcp::acting_forces(const Eigen::MatrixXd& v, const Eigen::VectorXd& force0_N) const {
  if (v.rows() != n_inputs())
    throw std::invalid_argument("ModalOcp: inputs must have " + std::to_string(n_inputs()) + " rows");
  if (!lag_) return u_max_.asDiagonal() * v;
  const Eigen::VectorXd f0 = scaled_force0(force0_N);
  Eigen::MatrixXd F;
  filter_forces(v, &f0, &F);
  return u_max_.asDiagonal() * F;
}

Eigen::VectorXd ModalOcp::simulate(const Eigen::VectorXd& x0, const Eigen::MatrixXd& forces_N,
                                   const Eigen::VectorXd& load_N) const {
  if (x0.size() != 2 * n_modes() || forces_N.rows() != n_inputs())
    throw std::invalid_argument("ModalOcp::simulate: x0 needs " + std::to_string(2 * n_modes()) +
                                " entries and the forces " + std::to_string(n_inputs()) + " rows");
  if (load_N.size() != 0 && load_N.size() != n_modes())
    throw std::invalid_argument("ModalOcp::simulate: the load needs " + std::to_string(n_modes()) + " entries");
  if (forces_N.cols() == 0) return x0;
  const int n = n_modes();
  const Eigen::VectorXd z0 = to_modal(x0);
  const Eigen::ArrayXd g = load_N.size() > 0 ? Eigen::ArrayXd(V_.transpose() * load_N) : Eigen::ArrayXd::Zero(n);
  Eigen::ArrayXd a = z0.head(n).array(), b = z0.tail(n).array();
  for (Eigen::Index k = 0; k < forces_N.cols(); ++k) {
    const Eigen::ArrayXd w = (phi_s_ * forces_N.col(k).cwiseQuotient(u_max_)).array() + g;
    const Eigen::ArrayXd am = c11_ * a + c12_ * b + cm1_ * w;
    const Eigen::ArrayXd bm = c21_ * a + c22_ * b + cm2_ * w;
    a = 2.0 * am - a;
    b = 2.0 * bm - b;
  }
  Eigen::VectorXd z(2 * n);
  z.head(n) = a.matrix();
  z.tail(n) = b.matrix();
  return from_modal(z);
}

void ModalOcp::prepare_explicit_form() {
  const auto t0 = std::chrono::steady_clock::now();
  const int n = n_modes(), m = n_inputs(), N = n_steps();
  const Eigen::Index nv = n_variables();
  // H column by column: one Hessian product per variable (exact, and the same function as hessian_times).
  Eigen::MatrixXd H(nv, nv);
  Eigen::MatrixXd e = Eigen::MatrixXd::Zero(m, N), He;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  for (Eigen::Index j = 0; j < nv; ++j) {
    e.data()[j] = 1.0;
    sweep(zero, zero, e, false, &He);
    H.col(j) = Eigen::Map<const Eigen::VectorXd>(He.data(), nv);
    e.data()[j] = 0.0;
  }
  H = 0.5 * (H + H.transpose()).eval();
  // Inputs with no effect (a removed actuator's zero column of F_u): a unit diagonal keeps H invertible;
  // their true gradient is zero, so any value is optimal for them.
  for (Eigen::Index j = 0; j < nv; ++j)
    if (H.col(j).cwiseAbs().maxCoeff() == 0.0) H(j, j) = 1.0;
  Eigen::LLT<Eigen::MatrixXd> llt(H);
  if (llt.info() != Eigen::Success || !(llt.rcond() > kExplicitMinRcond)) return;  // GPCG only
  // G: the gradient at v = 0 from each modal unit initial state.
  Eigen::MatrixXd G(nv, 2 * n), grad;
  const Eigen::MatrixXd v0 = Eigen::MatrixXd::Zero(m, N);
  Eigen::VectorXd a0 = zero, b0 = zero;
  for (int j = 0; j < 2 * n; ++j) {
    (j < n ? a0[j] : b0[j - n]) = 1.0;
    sweep(a0, b0, v0, false, &grad);
    G.col(j) = Eigen::Map<const Eigen::VectorXd>(grad.data(), nv);
    (j < n ? a0[j] : b0[j - n]) = 0.0;
  }
  // With a lag, the same from each unit scaled initial force.
  Eigen::MatrixXd Gf;
  if (lag_) {
    Gf.resize(nv, m);
    Eigen::VectorXd f0 = Eigen::VectorXd::Zero(m);
    for (int i = 0; i < m; ++i) {
      f0[i] = 1.0;
      sweep(zero, zero, v0, false, &grad, &f0);
      Gf.col(i) = Eigen::Map<const Eigen::VectorXd>(grad.data(), nv);
      f0[i] = 0.0;
    }
  }
  // H^-1 = L^-T L^-1, both factors formed blockwise so that the triangular zeros cost nothing (about a
  // third of llt.solve(I)'s work).
  const Eigen::MatrixXd L = llt.matrixL();
  Eigen::MatrixXd Linv = Eigen::MatrixXd::Zero(nv, nv);
  for (Eigen::Index j0 = 0; j0 < nv; j0 += kInverseBlock) {
    const Eigen::Index jb = std::min<Eigen::Index>(kInverseBlock, nv - j0), rows = nv - j0;
    Eigen::MatrixXd X = Eigen::MatrixXd::Zero(rows, jb);
    X.topRows(jb).setIdentity();
    L.bottomRightCorner(rows, rows).triangularView<Eigen::Lower>().solveInPlace(X);
    Linv.block(j0, j0, rows, jb) = X;
  }
  Eigen::MatrixXd& Hinv = explicit_hessian_inverse_;
  Hinv = Eigen::MatrixXd::Zero(nv, nv);
  for (Eigen::Index k0 = 0; k0 < nv; k0 += kInverseBlock) {
    const Eigen::Index kb = std::min<Eigen::Index>(kInverseBlock, nv - k0), ke = k0 + kb;
    Hinv.topLeftCorner(ke, ke).selfadjointView<Eigen::Lower>().rankUpdate(Linv.block(k0, 0, kb, ke).transpose());
  }
  Hinv.triangularView<Eigen::StrictlyUpper>() = Hinv.transpose();
  unconstrained_gain_.noalias() = -explicit_hessian_inverse_ * G;
  gradient_gain_ = std::move(G);
  if (lag_) {
    unconstrained_force_gain_.noalias() = -explicit_hessian_inverse_ * Gf;
    gradient_force_gain_ = std::move(Gf);
  }
  if (spec_.load_prediction) {
    // The gradient at v = 0 per unit modal load: the shifted start b~0 = -e_i / w_i^2 (and the kZero linear term).
    Eigen::MatrixXd Gl(nv, n);
    Eigen::VectorXd e_i = Eigen::VectorXd::Zero(n);
    for (int i = 0; i < n; ++i) {
      e_i[i] = 1.0;
      const LoadShift sh = load_shift(e_i);
      sweep(zero, -sh.b_star, v0, false, &grad, nullptr, nullptr, sh.linear ? &sh.lin_b : nullptr);
      Gl.col(i) = Eigen::Map<const Eigen::VectorXd>(grad.data(), nv);
      e_i[i] = 0.0;
    }
    unconstrained_load_gain_.noalias() = -explicit_hessian_inverse_ * Gl;
    gradient_load_gain_ = std::move(Gl);
  }
  explicit_hessian_ = std::move(H);
  explicit_prepare_s_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const Eigen::MatrixXd& ModalOcp::explicit_hessian() const {
  if (!has_explicit_form()) throw std::logic_error("ModalOcp: the explicit form was not prepared (m N too large or H singular)");
  return explicit_hessian_;
}

const Eigen::MatrixXd& ModalOcp::explicit_hessian_inverse() const {
  if (!has_explicit_form()) throw std::logic_error("ModalOcp: the explicit form was not prepared (m N too large or H singular)");
  return explicit_hessian_inverse_;
}

void ModalOcp::unconstrained_minimiser(const Eigen::VectorXd& x0, Eigen::VectorXd* v_unc,
                                       const Eigen::VectorXd& force0_N, const Eigen::VectorXd& previous_command_N,
                                       const Eigen::VectorXd& load_N) const {
  if (!has_explicit_form()) throw std::logic_error("ModalOcp: the explicit form was not prepared (m N too large or H singular)");
  v_unc->noalias() = unconstrained_gain_ * to_modal(x0);
  if (load_N.size() > 0) v_unc->noalias() += unconstrained_load_gain_ * modal_load(load_N);
  if (lag_) v_unc->noalias() += unconstrained_force_gain_ * scaled_force0(force0_N);
  // The rate term's offset: its gradient at v = 0 is -2 rho v_-1 on step 0, so v_unc gains 2 rho H^-1_{:,0} v_-1.
  if (rate_weight_ > 0.0 && previous_command_N.size() > 0)
    v_unc->noalias() +=
        (2.0 * rate_weight_) * (explicit_hessian_inverse_.leftCols(n_inputs()) * scaled_previous(previous_command_N));
  // The acceleration term's offset: its gradient at v = 0 is -4 rho2 v_-1 on step 0 and 2 rho2 v_-1 on step 1.
  if (accel_weight_ > 0.0 && previous_command_N.size() > 0) {
    const int m = n_inputs();
    const Eigen::VectorXd p = scaled_previous(previous_command_N);
    v_unc->noalias() += (4.0 * accel_weight_) * (explicit_hessian_inverse_.leftCols(m) * p);
    if (n_steps() > 1) v_unc->noalias() -= (2.0 * accel_weight_) * (explicit_hessian_inverse_.middleCols(m, m) * p);
  }
}

void ModalOcp::gradient_at_zero(const Eigen::VectorXd& x0, Eigen::VectorXd* g0, const Eigen::VectorXd& force0_N,
                                const Eigen::VectorXd& previous_command_N, const Eigen::VectorXd& load_N) const {
  if (!has_explicit_form()) throw std::logic_error("ModalOcp: the explicit form was not prepared (m N too large or H singular)");
  g0->noalias() = gradient_gain_ * to_modal(x0);
  if (load_N.size() > 0) g0->noalias() += gradient_load_gain_ * modal_load(load_N);
  if (lag_) g0->noalias() += gradient_force_gain_ * scaled_force0(force0_N);
  if (rate_weight_ > 0.0 && previous_command_N.size() > 0)
    g0->head(n_inputs()) -= (2.0 * rate_weight_) * scaled_previous(previous_command_N);
  if (accel_weight_ > 0.0 && previous_command_N.size() > 0 && n_steps() > 1) {
    const int m = n_inputs();
    const Eigen::VectorXd p = scaled_previous(previous_command_N);
    g0->head(m) -= (4.0 * accel_weight_) * p;
    g0->segment(m, m) += (2.0 * accel_weight_) * p;
  }
}

Eigen::VectorXd ModalOcp::to_modal(const Eigen::VectorXd& x) const {
  const int n = n_modes();
  Eigen::VectorXd z(2 * n);
  z.head(n) = V_.transpose() * x.head(n);
  z.tail(n) = VtM_ * x.tail(n);
  return z;
}

double ModalOcp::energy(const Eigen::VectorXd& x) const {
  const Eigen::VectorXd z = to_modal(x);
  const int n = n_modes();
  return 0.5 * (z.head(n).squaredNorm() + z.tail(n).dot(omega2_.cwiseProduct(z.tail(n))));
}

Eigen::VectorXd ModalOcp::from_modal(const Eigen::VectorXd& z) const {
  const int n = n_modes();
  // p = M V a, q = V b; M V = VtM^T.
  Eigen::VectorXd x(2 * n);
  x.head(n) = VtM_.transpose() * z.head(n);
  x.tail(n) = V_ * z.tail(n);
  return x;
}

double ModalOcp::sweep(const Eigen::VectorXd& a0, const Eigen::VectorXd& b0, const Eigen::MatrixXd& v,
                       bool constant_terms, Eigen::MatrixXd* grad, const Eigen::VectorXd* force0,
                       const Eigen::VectorXd* prev, const Eigen::VectorXd* lin_b) const {
  const int n = n_modes();
  const int N = n_steps();
  if (v.rows() != n_inputs() || v.cols() != N)
    throw std::invalid_argument("ModalOcp: inputs must be " + std::to_string(n_inputs()) + " x " + std::to_string(N));
  // Workspace kept between calls (no allocation in the loop; large temporaries would be mmap'ed per call).
  Workspace& ws = workspace_;
  ws.w.resize(n, N);
  ws.Am.resize(n, N);
  ws.Bm.resize(n, N);
  if (lag_) {
    filter_forces(v, force0, &ws.F);  // the scaled forces that act
    ws.w.noalias() = phi_s_ * ws.F;
  } else {
    ws.w.noalias() = phi_s_ * v;  // modal forces per step
  }
  ws.a = a0;
  ws.b = b0;
  double* a = ws.a.data();
  double* b = ws.b.data();
  const double *c11 = c11_.data(), *c12 = c12_.data(), *c21 = c21_.data(), *c22 = c22_.data(), *cm1 = cm1_.data(),
               *cm2 = cm2_.data(), *w2 = omega2_.data(), *sa = stage_a_.data(), *sb = stage_b_.data();
  double J = 0.0;
  if (terminal_energy_ && constant_terms)
    for (int i = 0; i < n; ++i) J -= 0.5 * (a[i] * a[i] + w2[i] * b[i] * b[i]);
  double stage = 0.0;
  const double* ga_w = grid_dissipation_ ? grid_a_.data() : nullptr;
  if (grid_dissipation_) {
    ws.Ag.resize(n, N);  // the grid states a_k, k < N, for the adjoint
    if (constant_terms)
      for (int i = 0; i < n; ++i) J += ga_w[i] * a[i] * a[i];  // h |R^1/2 Q x_0|^2
  }
  for (int k = 0; k < N; ++k) {
    const double* wk = ws.w.col(k).data();
    double* am = ws.Am.col(k).data();
    double* bm = ws.Bm.col(k).data();
    if (grid_dissipation_) {
      // The difference form: the dissipation at the grid states x_1 .. x_{N-1} (x_0's is the constant above).
      double* ag = ws.Ag.col(k).data();
      const bool counted = k + 1 < N;
      for (int i = 0; i < n; ++i) {
        const double x = c11[i] * a[i] + c12[i] * b[i] + cm1[i] * wk[i];
        const double y = c21[i] * a[i] + c22[i] * b[i] + cm2[i] * wk[i];
        am[i] = x;
        bm[i] = y;
        stage += sa[i] * x * x + sb[i] * y * y;
        ag[i] = a[i];
        a[i] = 2.0 * x - a[i];
        b[i] = 2.0 * y - b[i];
        if (counted) stage += ga_w[i] * a[i] * a[i];
      }
      continue;
    }
    for (int i = 0; i < n; ++i) {
      const double x = c11[i] * a[i] + c12[i] * b[i] + cm1[i] * wk[i];
      const double y = c21[i] * a[i] + c22[i] * b[i] + cm2[i] * wk[i];
      am[i] = x;
      bm[i] = y;
      stage += sa[i] * x * x + sb[i] * y * y;
      a[i] = 2.0 * x - a[i];
      b[i] = 2.0 * y - b[i];
    }
  }
  J += stage;
  if (lin_b) J += lin_b->dot(ws.Bm.rowwise().sum());  // the load's linear term on the midpoint displacements
  const bool lowrank = Pa_.size() > 0;
  if (lowrank) {
    ws.PaA.noalias() = Pa_ * ws.Am;
    ws.PbB.noalias() = Pb_ * ws.Bm;
    J += ws.PaA.squaredNorm() + ws.PbB.squaredNorm();
  }
  if (terminal_energy_)
    for (int i = 0; i < n; ++i) J += 0.5 * (a[i] * a[i] + w2[i] * b[i] * b[i]);
  if (input_scale_.size() > 0) J += (v.array().square().colwise() * input_scale_).sum();
  if (rate_weight_ > 0.0) {
    double rate = 0.0;
    for (int k = 0; k < N; ++k)
      rate += k > 0 ? (v.col(k) - v.col(k - 1)).squaredNorm() : (prev ? (v.col(0) - *prev).squaredNorm() : v.col(0).squaredNorm());
    J += rate_weight_ * rate;
  }
  // rho2 sum |e_k|^2, e_k = v_k+1 - 2 v_k + v_k-1, k = 0 .. N-2, v_-1 = prev (zero without it).
  if (accel_weight_ > 0.0 && N > 1) {
    double acc = 0.0;
    for (int k = 0; k + 1 < N; ++k) {
      Eigen::VectorXd e = v.col(k + 1) - 2.0 * v.col(k);
      if (k > 0) e += v.col(k - 1);
      else if (prev) e += *prev;
      acc += e.squaredNorm();
    }
    J += accel_weight_ * acc;
  }
  if (!grad) return J;

  // Stage gradient with respect to z_mid, G = 2 S z_mid; only the low-rank part needs a product.
  if (lowrank) {
    ws.Ga.noalias() = 2.0 * Pa_.transpose() * ws.PaA;
    ws.Gb.noalias() = 2.0 * Pb_.transpose() * ws.PbB;
  }
  // Adjoint: lambda_k = dJ/dz_k (cost to go). mu_k = G_k + 2 lambda_{k+1}, dJ/dw_k = c^T mu_k,
  // lambda_k = C^T mu_k - lambda_{k+1}. The gradient dJ/dw overwrites w.
  double* la = ws.a.data();  // z_N -> lambda_N in place
  double* lb = ws.b.data();
  for (int i = 0; i < n; ++i) {
    if (terminal_energy_) {
      lb[i] = w2[i] * lb[i];
    } else {
      la[i] = 0.0;
      lb[i] = 0.0;
    }
  }
  for (int k = N - 1; k >= 0; --k) {
    const double* am = ws.Am.col(k).data();
    const double* bm = ws.Bm.col(k).data();
    const double* ga = lowrank ? ws.Ga.col(k).data() : nullptr;
    const double* gb = lowrank ? ws.Gb.col(k).data() : nullptr;
    double* gw = ws.w.col(k).data();
    for (int i = 0; i < n; ++i) {
      double ma = 2.0 * sa[i] * am[i] + 2.0 * la[i];
      double mb = 2.0 * sb[i] * bm[i] + 2.0 * lb[i];
      if (lowrank) {
        ma += ga[i];
        mb += gb[i];
      }
      if (lin_b) mb += (*lin_b)[i];
      gw[i] = cm1[i] * ma + cm2[i] * mb;
      const double la_new = c11[i] * ma + c21[i] * mb - la[i];
      lb[i] = c12[i] * ma + c22[i] * mb - lb[i];
      la[i] = la_new;
    }
    if (grid_dissipation_ && k > 0) {  // d/da_k of h d a_k^2 at the grid state x_k
      const double* ag = ws.Ag.col(k).data();
      for (int i = 0; i < n; ++i) la[i] += 2.0 * ga_w[i] * ag[i];
    }
  }
  grad->resize(n_inputs(), N);
  grad->noalias() = phi_s_.transpose() * ws.w;
  if (lag_) {
    // The lag's transpose: with g_k = dJ/dF_k, m_k = g_k + a m_{k+1} (m_N = 0) and dJ/dv_k = (1 - a) m_k.
    const int m = n_inputs();
    const double* fa = lag_a_.data();
    const double* fb = lag_b_.data();
    for (int k = N - 1; k >= 0; --k) {
      double* gk = grad->col(k).data();
      const double* next = k + 1 < N ? ws.F.col(k + 1).data() : nullptr;  // m_{k+1}, kept in ws.F
      double* mk = ws.F.col(k).data();
      for (int i = 0; i < m; ++i) {
        mk[i] = gk[i] + (next ? fa[i] * next[i] : 0.0);
        gk[i] = fb[i] * mk[i];
      }
    }
  }
  if (input_scale_.size() > 0) grad->array() += 2.0 * (v.array().colwise() * input_scale_);
  if (rate_weight_ > 0.0) {
    const double r2 = 2.0 * rate_weight_;
    for (int k = 0; k < N; ++k) {
      if (k > 0) {
        grad->col(k) += r2 * (v.col(k) - v.col(k - 1));
      } else if (prev) {
        grad->col(0) += r2 * (v.col(0) - *prev);
      } else {
        grad->col(0) += r2 * v.col(0);
      }
      if (k + 1 < N) grad->col(k) -= r2 * (v.col(k + 1) - v.col(k));
    }
  }
  if (accel_weight_ > 0.0 && N > 1) {
    const double a2 = 2.0 * accel_weight_;
    for (int k = 0; k + 1 < N; ++k) {
      Eigen::VectorXd e = v.col(k + 1) - 2.0 * v.col(k);
      if (k > 0) e += v.col(k - 1);
      else if (prev) e += *prev;
      grad->col(k + 1) += a2 * e;
      grad->col(k) -= 2.0 * a2 * e;
      if (k > 0) grad->col(k - 1) += a2 * e;
    }
  }
  return J;
}

double ModalOcp::objective(const Eigen::VectorXd& x0, const Eigen::MatrixXd& v, Eigen::MatrixXd* grad,
                           const Eigen::VectorXd& force0_N, const Eigen::VectorXd& previous_command_N,
                           const Eigen::VectorXd& load_N) const {
  if (x0.size() != 2 * n_modes())
    throw std::invalid_argument("ModalOcp: x0 has " + std::to_string(x0.size()) + " entries, expected " +
                                std::to_string(2 * n_modes()));
  const Eigen::VectorXd z0 = to_modal(x0);
  Eigen::VectorXd prev;
  if (uses_previous()) prev = scaled_previous(previous_command_N);
  const Eigen::VectorXd* prev_p = uses_previous() ? &prev : nullptr;
  if (load_N.size() > 0) {
    // The loaded prediction from x0 is the unloaded one from x0 - x*, plus x* (header's prose).
    const LoadShift sh = load_shift(modal_load(load_N));
    const Eigen::VectorXd b0 = z0.tail(n_modes()) - sh.b_star;
    const Eigen::VectorXd* lin = sh.linear ? &sh.lin_b : nullptr;
    if (lag_) {
      const Eigen::VectorXd f0 = scaled_force0(force0_N);
      return sweep(z0.head(n_modes()), b0, v, true, grad, &f0, prev_p, lin) + sh.constant;
    }
    return sweep(z0.head(n_modes()), b0, v, true, grad, nullptr, prev_p, lin) + sh.constant;
  }
  if (lag_) {
    const Eigen::VectorXd f0 = scaled_force0(force0_N);
    return sweep(z0.head(n_modes()), z0.tail(n_modes()), v, true, grad, &f0, prev_p);
  }
  return sweep(z0.head(n_modes()), z0.tail(n_modes()), v, true, grad, nullptr, prev_p);
}

Eigen::VectorXd ModalOcp::modal_load(const Eigen::VectorXd& load_N) const {
  if (!spec_.load_prediction)
    throw std::invalid_argument("ModalOcp: a load in the prediction needs OcpSpec::load_prediction");
  if (load_N.size() != n_modes())
    throw std::invalid_argument("ModalOcp: the load has " + std::to_string(load_N.size()) + " entries, expected " +
                                std::to_string(n_modes()));
  return V_.transpose() * load_N;
}

ModalOcp::LoadShift ModalOcp::load_shift(const Eigen::VectorXd& g) const {
  LoadShift sh;
  sh.b_star.resize(n_modes());
  for (int i = 0; i < n_modes(); ++i) {
    if (!(omega2_[i] > 0.0))
      throw std::invalid_argument("ModalOcp: a load needs every mode stiff (mode " + std::to_string(i) +
                                  " has w^2 = 0: no loaded equilibrium)");
    sh.b_star[i] = g[i] / omega2_[i];
  }
  if (spec_.load_reference == LoadReference::kZero) {
    // x^T W x = x~^T W x~ + 2 x*^T W x~ + x*^T W x*, x* = (0, b*): only the b part of the stage weight.
    Eigen::VectorXd Sb = stage_b_.matrix().cwiseProduct(sh.b_star);
    double c = sh.b_star.dot(Sb);
    if (Pb_.size() > 0) {
      const Eigen::VectorXd Pbb = Pb_ * sh.b_star;
      Sb.noalias() += Pb_.transpose() * Pbb;
      c += Pbb.squaredNorm();
    }
    sh.lin_b = 2.0 * Sb;
    sh.constant = n_steps() * c;
    sh.linear = true;
  }
  return sh;
}

Eigen::VectorXd ModalOcp::loaded_equilibrium(const Eigen::VectorXd& load_N) const {
  if (load_N.size() != n_modes())
    throw std::invalid_argument("ModalOcp: the load has " + std::to_string(load_N.size()) + " entries, expected " +
                                std::to_string(n_modes()));
  const int n = n_modes();
  Eigen::VectorXd z = Eigen::VectorXd::Zero(2 * n);
  const Eigen::VectorXd g = V_.transpose() * load_N;
  for (int i = 0; i < n; ++i) {
    if (!(omega2_[i] > 0.0))
      throw std::invalid_argument("ModalOcp: mode " + std::to_string(i) + " has w^2 = 0: no loaded equilibrium");
    z[n + i] = g[i] / omega2_[i];
  }
  return from_modal(z);
}

Eigen::VectorXd ModalOcp::load_residual(const Eigen::VectorXd& x0, const Eigen::VectorXd& force_N,
                                        const Eigen::VectorXd& x1) const {
  const int n = n_modes();
  if (x0.size() != 2 * n || x1.size() != 2 * n || force_N.size() != n_inputs())
    throw std::invalid_argument("ModalOcp::load_residual: states need " + std::to_string(2 * n) +
                                " entries and the force " + std::to_string(n_inputs()));
  const Eigen::VectorXd z0 = to_modal(x0), z1 = to_modal(x1);
  const Eigen::ArrayXd a0 = z0.head(n).array(), b0 = z0.tail(n).array();
  const Eigen::ArrayXd a1 = z1.head(n).array(), b1 = z1.tail(n).array();
  const Eigen::ArrayXd wu = (phi_s_ * force_N.cwiseQuotient(u_max_)).array();
  const Eigen::ArrayXd g = (a1 - a0) / spec_.h_s + damping_.array() * 0.5 * (a0 + a1) +
                           omega2_.array() * 0.5 * (b0 + b1) - wu;
  return VtM_.transpose() * g.matrix();  // f = M V g (V^T f = g)
}

void ModalOcp::hessian_times(const Eigen::MatrixXd& s, Eigen::MatrixXd* hs) const {
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n_modes());
  sweep(zero, zero, s, false, hs);
}

Eigen::MatrixXd ModalOcp::adjoint_trajectory(const Eigen::VectorXd& x0, const Eigen::MatrixXd& v) const {
  // Re-run the sweep keeping the modal adjoints lambda_k = dJ/dz_k of the least-squares form, map them to
  // physical coordinates (dJ/dx = T^T dJ/dz with a = V^T p, b = V^T M q) and subtract Q x_k, the adjoint of
  // H(x_k) (the least-squares form is the paper's cost plus H(x_N) - H(x_0)). Per unit time: the discrete
  // gradient is h times the continuous one, which the cost-to-go derivative already is (no 1/h needed).
  if (has_smoothing())
    throw std::logic_error("ModalOcp::adjoint_trajectory: the paper's cost only (no smoothing terms)");
  const int n = n_modes();
  const int N = n_steps();
  const Eigen::VectorXd z0 = to_modal(x0);
  const Eigen::MatrixXd w = phi_s_ * (lag_ ? Eigen::MatrixXd(acting_forces(v).array().colwise() / u_max_.array()) : v);
  Eigen::MatrixXd Am(n, N), Bm(n, N), Z(2 * n, N + 1);
  Eigen::ArrayXd a = z0.head(n).array(), b = z0.tail(n).array();
  Z.col(0) = z0;
  for (int k = 0; k < N; ++k) {
    const auto wk = w.col(k).array();
    const Eigen::ArrayXd am = c11_ * a + c12_ * b + cm1_ * wk;
    const Eigen::ArrayXd bm = c21_ * a + c22_ * b + cm2_ * wk;
    Am.col(k) = am.matrix();
    Bm.col(k) = bm.matrix();
    a = 2.0 * am - a;
    b = 2.0 * bm - b;
    Z.col(k + 1).head(n) = a.matrix();
    Z.col(k + 1).tail(n) = b.matrix();
  }
  Eigen::MatrixXd Ga = 2.0 * (stage_a_.matrix().asDiagonal() * Am);
  Eigen::MatrixXd Gb = 2.0 * (stage_b_.matrix().asDiagonal() * Bm);
  if (Pa_.size() > 0) {
    Ga.noalias() += 2.0 * Pa_.transpose() * (Pa_ * Am);
    Gb.noalias() += 2.0 * Pb_.transpose() * (Pb_ * Bm);
  }
  Eigen::ArrayXd la = Eigen::ArrayXd::Zero(n), lb = Eigen::ArrayXd::Zero(n);
  if (terminal_energy_) {
    la = a;
    lb = omega2_.array() * b;
  }
  Eigen::MatrixXd L(2 * n, N + 1);
  auto store = [&](int k) {
    Eigen::VectorXd lam(2 * n);
    lam.head(n) = V_ * la.matrix();              // dJ/dp = V dJ/da
    lam.tail(n) = VtM_.transpose() * lb.matrix();  // dJ/dq = M V dJ/db
    const Eigen::VectorXd x = from_modal(Z.col(k));
    Eigen::VectorXd Qx(2 * n);
    Qx.head(n) = V_ * (V_.transpose() * x.head(n));   // M^-1 p = V V^T p
    Qx.tail(n) = VtM_.transpose() * (omega2_.asDiagonal() * (VtM_ * x.tail(n)));  // K q = M V W^2 V^T M q
    L.col(k) = lam - (terminal_energy_ ? Qx : Eigen::VectorXd::Zero(2 * n));
  };
  store(N);
  for (int k = N - 1; k >= 0; --k) {
    const Eigen::ArrayXd ma = Ga.col(k).array() + 2.0 * la;
    const Eigen::ArrayXd mb = Gb.col(k).array() + 2.0 * lb;
    const Eigen::ArrayXd la_new = c11_ * ma + c21_ * mb - la;
    lb = c12_ * ma + c22_ * mb - lb;
    la = la_new;
    store(k);
  }
  return L;
}

}  // namespace hil::mpc
