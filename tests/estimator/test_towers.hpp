#pragma once
// Structures for the estimator tests. shear_tower(): a synthetic six-storey shear building (one lateral DOF
// per storey, an actuator in each storey, displacement, stroke and stroke-rate sensors) that needs nothing
// but model/ph_model.hpp.
#include <string>

#include <Eigen/Dense>

#include "model/ph_model.hpp"

namespace hil::test {

struct TestTower {
  model::PhModel model;
  Eigen::RowVectorXd top_displacement;  // selects the top-storey displacement (m) from the full state
};

inline TestTower shear_tower(int storeys = 6) {
  constexpr double kStoreyMass_kg = 1.0e4;
  constexpr double kStoreyStiffness_N_m = 2.0e7;
  constexpr double kWindForcePerStorey_N = 1.0e5;  // (i / storeys) * this at storey i, as in the paper
  constexpr double kDisplacementNoise_m = 1e-4;
  constexpr double kStrokeNoise_m = 2e-5;
  constexpr double kStrokeRateNoise_m_s = 2e-4;
  const int n = storeys;
  Eigen::MatrixXd M = Eigen::MatrixXd::Identity(n, n) * kStoreyMass_kg;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    K(i, i) += kStoreyStiffness_N_m;  // storey i's columns between level i and level i-1 (ground for i = 0)
    if (i > 0) { K(i - 1, i - 1) += kStoreyStiffness_N_m; K(i, i - 1) -= kStoreyStiffness_N_m; K(i - 1, i) -= kStoreyStiffness_N_m; }
  }
  Eigen::MatrixXd D = 0.05 * M + 0.005 * K;
  Eigen::MatrixXd Fu = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) { Fu(i, i) = 1.0; if (i > 0) Fu(i - 1, i) = -1.0; }
  TestTower t{model::make_ph_model(M, D, K, Fu), Eigen::RowVectorXd::Zero(2 * n)};
  t.model.name = "shear-tower-" + std::to_string(n);
  t.model.u_max = Eigen::VectorXd::Constant(n, 1e5);
  // Sensors: every storey's displacement, every actuator's stroke and stroke rate.
  const int ns = 3 * n;
  t.model.C = Eigen::MatrixXd::Zero(ns, 2 * n);
  const Eigen::MatrixXd Minv = M.inverse();
  for (int i = 0; i < n; ++i) {
    t.model.C(i, n + i) = 1.0;
    t.model.sensors.push_back({"disp_" + std::to_string(i + 1), model::SensorKind::kDisplacement, kDisplacementNoise_m});
  }
  for (int a = 0; a < n; ++a) {
    t.model.C.block(n + a, n, 1, n) = Fu.col(a).transpose();
    t.model.sensors.push_back({"stroke_" + std::to_string(a + 1), model::SensorKind::kStroke, kStrokeNoise_m});
  }
  for (int a = 0; a < n; ++a) {
    t.model.C.block(2 * n + a, 0, 1, n) = Fu.col(a).transpose() * Minv;
    t.model.sensors.push_back({"stroke_rate_" + std::to_string(a + 1), model::SensorKind::kStrokeRate, kStrokeRateNoise_m_s});
  }
  Eigen::VectorXd f(n);
  for (int i = 0; i < n; ++i) f(i) = kWindForcePerStorey_N * (i + 1) / n;
  t.model.x0 = Eigen::VectorXd::Zero(2 * n);
  t.model.x0.tail(n) = K.ldlt().solve(f);
  t.top_displacement(2 * n - 1) = 1.0;
  return t;
}

}  // namespace hil::test
