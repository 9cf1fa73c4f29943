#pragma once
// Small synthetic structures for the OCP tests: a Rayleigh-damped shear frame (a chain of storeys with two
// lateral DOFs each, coupled by springs) with actuators between neighbouring storeys, initially deflected by
// a static lateral load. They have the paper's structure (pH form, Rayleigh damping, box constraints) at a
// size where Ipopt and dense checks are quick.

#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"
#include "mpc/ocp.hpp"

namespace hil::mpc::test {

struct SyntheticFrame {
  hil::model::PhModel model;
  std::vector<int> top_dofs;  // the DOFs of the upmost storey
};

// storeys levels, 2 DOFs (x, y) each; storey masses m_kg, storey stiffness k_N_per_m (x) and 1.3 k (y), a
// weak x-y coupling; an actuator per storey and direction between level i-1 and i; x0 = K^-1 f, f lateral.
inline SyntheticFrame make_shear_frame(int storeys = 6, double u_max_N = 1e5, double load_N = 1e5,
                                       double k_N_per_m = 4e7) {
  const int n = 2 * storeys;
  const double m_kg = 2000.0, k = k_N_per_m;
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n), K = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < storeys; ++i)
    for (int c = 0; c < 2; ++c) M(2 * i + c, 2 * i + c) = m_kg * (1.0 + 0.1 * i);
  // consistent-like coupling in the mass so that M is not diagonal
  for (int i = 0; i + 1 < storeys; ++i)
    for (int c = 0; c < 2; ++c) {
      M(2 * i + c, 2 * (i + 1) + c) = M(2 * (i + 1) + c, 2 * i + c) = 0.05 * m_kg;
    }
  Eigen::MatrixXd Fu = Eigen::MatrixXd::Zero(n, 2 * storeys);
  for (int i = 0; i < storeys; ++i)
    for (int c = 0; c < 2; ++c) {
      const double kc = (c == 0 ? 1.0 : 1.3) * k * (1.0 - 0.05 * i);
      const int a = 2 * i + c;
      K(a, a) += kc;
      if (i > 0) {
        const int b = 2 * (i - 1) + c;
        K(b, b) += kc;
        K(a, b) -= kc;
        K(b, a) -= kc;
        Fu(b, 2 * i + c) = -1.0;
      }
      Fu(a, 2 * i + c) = 1.0;
    }
  for (int i = 0; i < storeys; ++i) {  // x-y coupling, positive semidefinite: c (e_x - e_y)(e_x - e_y)^T
    const double c = 0.1 * k;
    K(2 * i, 2 * i) += c;
    K(2 * i + 1, 2 * i + 1) += c;
    K(2 * i, 2 * i + 1) -= c;
    K(2 * i + 1, 2 * i) -= c;
  }
  const Eigen::MatrixXd D = 0.05 * M + 0.005 * K;
  SyntheticFrame f{hil::model::make_ph_model(M, D, K, Fu), {}};
  f.model.name = "synthetic shear frame";
  f.model.u_max = Eigen::VectorXd::Constant(Fu.cols(), u_max_N);
  Eigen::VectorXd load = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < storeys; ++i) load[2 * i] = load_N * (i + 1) / storeys;
  f.model.x0 = Eigen::VectorXd::Zero(2 * n);
  f.model.x0.tail(n) = K.ldlt().solve(load);
  f.top_dofs = {n - 2, n - 1};
  return f;
}

// The top-storey rows and columns of Q as momentum and displacement blocks: p^T Wp p + q^T Wq q with
// Wp = (M^-1)_SS and Wq = K_SS, S the frame's top DOFs (the "state-block" reading of the top-storey weight).
struct StateBlocks {
  Eigen::MatrixXd Wp, Wq;
};
inline StateBlocks top_storey_blocks(const SyntheticFrame& f) {
  const int n = f.model.n_dof();
  StateBlocks b{Eigen::MatrixXd::Zero(n, n), Eigen::MatrixXd::Zero(n, n)};
  const Eigen::MatrixXd Minv = f.model.M.inverse();
  for (int a : f.top_dofs)
    for (int c : f.top_dofs) {
      b.Wp(a, c) = Minv(a, c);
      b.Wq(a, c) = f.model.K(a, c);
    }
  return b;
}


// The paper's form of the cost, simulated in physical coordinates with model/ph_model.hpp's midpoint step
// (independent of the modal code): h sum ((x_mid - r)^T W (x_mid - r) + u^T y_mid) or the same with mu |u|^2.
// `load` (a force per DOF, held over the horizon) enters as extra inputs that supply no u^T y; r = 0 unless given.
inline double physical_cost(const hil::model::PhModel& model, const OcpSpec& spec, const Eigen::MatrixXd& W,
                            const Eigen::MatrixXd& u, const Eigen::VectorXd& load = {},
                            const Eigen::VectorXd& r = {}) {
  const int n = model.n_dof(), m = model.n_inputs();
  hil::model::PhModel loaded;
  if (load.size() > 0) {
    Eigen::MatrixXd Fu_aug(n, m + n);
    Fu_aug << model.Fu, Eigen::MatrixXd::Identity(n, n);
    loaded = hil::model::make_ph_model(model.M, model.D, model.K, Fu_aug);
  }
  const auto disc = hil::model::discretise_midpoint(load.size() > 0 ? loaded : model, spec.h_s);
  Eigen::VectorXd x = model.x0, ua(m + load.size());
  double J = 0.0;
  for (int k = 0; k < spec.n_steps; ++k) {
    if (load.size() > 0) ua << u.col(k), load; else ua = u.col(k);
    const Eigen::VectorXd x1 = disc.step(x, ua);
    const Eigen::VectorXd xm = 0.5 * (x + x1);
    const Eigen::VectorXd d = r.size() > 0 ? Eigen::VectorXd(xm - r) : xm;
    J += spec.h_s * d.dot(W * d);
    if (spec.cost == ControlCost::kSuppliedEnergy)
      J += spec.h_s * hil::model::supplied_power(model, xm, u.col(k));
    else
      J += spec.h_s * spec.mu * u.col(k).squaredNorm();
    x = x1;
  }
  return J;
}

}  // namespace hil::mpc::test
