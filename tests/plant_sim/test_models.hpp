#pragma once
// Models for the plant_sim tests: a synthetic spring-mass chain (Rayleigh or non-classical damping) and the
// paper's tower from deploy/buildings/paper-6storey.toml; and exact reference solutions.
#include <cmath>
#include <string>

#include <Eigen/Dense>
#include <unsupported/Eigen/MatrixFunctions>

#include "model/building.hpp"
#include "model/ph_model.hpp"
#include "plant_sim/integrator.hpp"
#include "tests/support/child_process.hpp"

namespace hil::plant::test {

// n masses in a chain fixed at one end; actuators between consecutive masses (m = n_inputs <= n).
inline model::PhModel chain_model(int n, int n_inputs, bool rayleigh = true) {
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n), K = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    M(i, i) = 100.0 + 10.0 * i;
    const double k = 2e5 * (1.0 + 0.3 * i);
    K(i, i) += k;
    if (i > 0) { K(i - 1, i - 1) += k; K(i - 1, i) -= k; K(i, i - 1) -= k; }
  }
  Eigen::MatrixXd D = 0.05 * M + 0.005 * K;
  if (!rayleigh) { D(0, 0) += 50.0; }  // a local damper: Phi^T D Phi no longer diagonal
  Eigen::MatrixXd Fu = Eigen::MatrixXd::Zero(n, n_inputs);
  for (int j = 0; j < n_inputs; ++j) {
    Fu(j, j) = -1.0;
    if (j + 1 < n) Fu(j + 1, j) = 1.0;
  }
  model::PhModel m = model::make_ph_model(M, D, K, Fu);
  m.name = "chain";
  m.x0 = Eigen::VectorXd::Zero(2 * n);
  for (int i = 0; i < n; ++i) m.x0[n + i] = 1e-3 * (i + 1);  // displaced, at rest
  m.u_max = Eigen::VectorXd::Constant(n_inputs, 1000.0);
  m.C = Eigen::MatrixXd::Zero(2, 2 * n);
  m.C(0, 2 * n - 1) = 1.0;  // displacement of the last mass
  m.C(1, n - 1) = 1.0 / M(n - 1, n - 1);  // its velocity
  m.sensors = {{"tip_displacement", model::SensorKind::kDisplacement, 1e-5},
               {"tip_velocity", model::SensorKind::kVelocity, 1e-4}};
  return m;
}

inline std::string paper_building_file() { return hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml"; }

// Exact x(t) of x' = A x + B u (u constant) by the matrix exponential of the augmented matrix.
inline Eigen::VectorXd exact_step(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::VectorXd& x,
                                  const Eigen::VectorXd& u, double h) {
  const int n = static_cast<int>(A.rows()), m = static_cast<int>(B.cols());
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(n + m, n + m);
  aug.topLeftCorner(n, n) = A * h;
  aug.topRightCorner(n, m) = B * h;
  const Eigen::MatrixXd E = aug.exp();
  return E.topLeftCorner(n, n) * x + E.topRightCorner(n, m) * u;
}

// Exact uncontrolled decay of a classically damped model, mode by mode (closed-form 2x2 exponentials of
// v' = -c v - w^2 eta, eta' = v), evaluated at time t: returns H(x(t)).
class ModalReference {
 public:
  explicit ModalReference(const model::PhModel& m) {
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(m.K, m.M);
    const Eigen::MatrixXd Phi = eig.eigenvectors();
    w2_ = eig.eigenvalues();
    c_ = (Phi.transpose() * m.D * Phi).diagonal();
    const int nd = m.n_dof();
    v0_ = Phi.transpose() * m.x0.head(nd);
    eta0_ = Phi.transpose() * m.M * m.x0.tail(nd);
  }
  double hamiltonian(double t) const {
    double h = 0.0;
    for (int i = 0; i < w2_.size(); ++i) {
      Eigen::Matrix2d a;
      a << -c_[i], -w2_[i], 1.0, 0.0;
      const Eigen::Matrix2d e = (a * t).exp();
      const Eigen::Vector2d z = e * Eigen::Vector2d(v0_[i], eta0_[i]);
      h += 0.5 * (z[0] * z[0] + w2_[i] * z[1] * z[1]);
    }
    return h;
  }

 private:
  Eigen::VectorXd w2_, c_, v0_, eta0_;
};

// The forced chain tests push several times the chain's initial energy (about 1 J) through it, and check the
// account to 1e-6 of that small H0: tighter tolerances than plant_sim's defaults (which close the tower's account
// to about 4e-8 of its H0, see the tower tests in integrator_test.cpp).
inline IntegratorOptions chain_forced_options() {
  IntegratorOptions o;
  o.relative_tolerance = 1e-9;
  o.absolute_tolerance_fraction = 1e-10;
  return o;
}

}  // namespace hil::plant::test
