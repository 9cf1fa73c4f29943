#pragma once
// Structure-preserving model reduction by modal truncation.
//
// The generalised eigenproblem K v = w^2 M v of the full model gives M-orthonormal modes Phi
// (Phi^T M Phi = I, Phi^T K Phi = diag(w^2)). With Rayleigh damping D = alpha M + beta K the modes
// decouple: Phi^T D Phi = diag(alpha + beta w^2). Keeping r of them, q ~ Phi_r eta, and projecting
// (Galerkin, which keeps the port-Hamiltonian structure) gives again
//
//   M_r = I,  K_r = diag(w_r^2),  D_r = Phi_r^T D Phi_r,  F_u,r = Phi_r^T F_u,
//   x_r = (p_r, eta) = (eta', eta),  J_r, R_r, Q_r, B_r from make_ph_model,  C_r = C V,
//
// so H_r(x_r) = H(V x_r) exactly, R_r is positive semidefinite and the reduced model is passive with the
// same input and the same collocated output y = F_u^T q' (approximately). The maps between the states are
//
//   x_full ~ V x_r,   V = blkdiag(M Phi_r, Phi_r)      (p = M q', q = Phi_r eta)
//   x_r = W^T x_full, W = blkdiag(Phi_r, M Phi_r)      (the M-orthogonal projection; W^T V = I)
//
// Which modes: ReductionOptions (model/building.hpp) keeps the n_modes lowest and/or all modes up to
// max_frequency_hz. With static_correction the kept modes are enriched with the static shapes K^-1 F_u
// (one per actuator) and the initial state's shapes q0 and M^-1 p0, and the enlarged basis is
// re-diagonalised by Rayleigh-Ritz: the reduced model stays diagonal in M and K (and in D for Rayleigh
// damping), reproduces the actuators' static response exactly and represents x0 exactly. For non-Rayleigh
// D (imported models) D_r is full but still symmetric positive semidefinite.
//
// Cost: one dense generalised symmetric eigenproblem of size n_dof (152: a few milliseconds).

#include <Eigen/Dense>

#include "model/building.hpp"
#include "model/ph_model.hpp"

namespace hil::model {

// Undamped modes of M q'' + K q = 0, ascending: omega_rad_s(i)^2 and M-orthonormal mode shapes Phi.col(i).
struct ModalBasis {
  Eigen::VectorXd omega_rad_s;
  Eigen::MatrixXd Phi;
  Eigen::VectorXd frequencies_hz() const;
};
// Throws std::invalid_argument if the model has no M and K (a general J, R, Q import).
ModalBasis modal_analysis(const PhModel& model);

// The lowest `count` natural frequencies in Hz (all with count < 0).
Eigen::VectorXd natural_frequencies_hz(const PhModel& model, int count = -1);

struct ReducedModel {
  PhModel model;          // in J, R, Q, B form; dofs empty (modal coordinates), other labels copied
  Eigen::MatrixXd V;      // n_state x n_state_r: x_full ~ V x_reduced
  Eigen::MatrixXd W;      // n_state x n_state_r: x_reduced = W^T x_full
  Eigen::MatrixXd Phi;    // n_dof x r: the reduction basis for q (M-orthonormal)
  Eigen::VectorXd frequencies_hz;  // r natural frequencies of the reduced model (Ritz values)
  int n_modes = 0;        // kept eigenmodes
  int n_static = 0;       // extra static-correction shapes (0 without static correction)
  int order() const { return model.n_state(); }  // reduced state dimension 2 (n_modes + n_static)
};

// Throws std::invalid_argument if the options keep no mode or the model has no M and K.
ReducedModel reduce_modal(const PhModel& model, const ReductionOptions& options);

}  // namespace hil::model
