#include <gtest/gtest.h>

#include <random>

#include "model/ph_model.hpp"

namespace {
using hil::model::PhModel;

// A damped chain of n masses with one actuator between each neighbouring pair.
PhModel chain(int n) {
  Eigen::MatrixXd M = Eigen::MatrixXd::Identity(n, n) * 2.0;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    K(i, i) += 1000.0;
    if (i + 1 < n) { K(i, i) += 1000.0; K(i + 1, i + 1) += 1000.0; K(i, i + 1) -= 1000.0; K(i + 1, i) -= 1000.0; }
  }
  Eigen::MatrixXd D = 0.05 * M + 0.005 * K;
  Eigen::MatrixXd Fu = Eigen::MatrixXd::Zero(n, n - 1);
  for (int j = 0; j + 1 < n; ++j) { Fu(j, j) = -1.0; Fu(j + 1, j) = 1.0; }
  return hil::model::make_ph_model(M, D, K, Fu);
}

TEST(PhModel, StructureOfJRQ) {
  PhModel m = chain(5);
  EXPECT_EQ(m.n_state(), 10);
  EXPECT_LT((m.J + m.J.transpose()).norm(), 1e-14);
  EXPECT_LT((m.R - m.R.transpose()).norm(), 1e-14);
  EXPECT_GE(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(m.R).eigenvalues().minCoeff(), -1e-12);
}

TEST(PhModel, MidpointKeepsDiscreteEnergyBalance) {
  PhModel m = chain(6);
  const double h = 1e-3;
  auto d = hil::model::discretise_midpoint(m, h);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-10.0, 10.0);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(m.n_state());
  x(m.n_dof()) = 0.01;
  for (int k = 0; k < 300; ++k) {
    Eigen::VectorXd u(m.n_inputs());
    for (int i = 0; i < u.size(); ++i) u(i) = U(rng);
    Eigen::VectorXd x1 = d.step(x, u);
    auto e = hil::model::midpoint_step_energy(m, h, x, x1, u);
    const double lhs = hil::model::hamiltonian(m, x1) - hil::model::hamiltonian(m, x);
    EXPECT_NEAR(lhs, e.supplied_J - e.dissipated_J, 1e-12 * std::max(1.0, hil::model::hamiltonian(m, x)));
    x = x1;
  }
}

TEST(PhModel, RejectsNonSymmetricMass) {
  Eigen::MatrixXd M = Eigen::MatrixXd::Identity(2, 2);
  M(0, 1) = 0.5;
  EXPECT_THROW(hil::model::make_ph_model(M, M, M, Eigen::MatrixXd::Zero(2, 1)), std::invalid_argument);
}

}  // namespace
