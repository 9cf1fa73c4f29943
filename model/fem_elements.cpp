#include "model/fem_elements.hpp"

namespace hil::model::fem {

ElementMatrices beam_local(double L, double E, double G, double rho, double A, double Iy, double Iz, double It) {
  ElementMatrices em;
  em.K = Eigen::MatrixXd::Zero(12, 12);
  em.M = Eigen::MatrixXd::Zero(12, 12);
  auto add2 = [](Eigen::MatrixXd& X, int i, int j, double c) {  // c [1 -1; -1 1] on (i, j)
    X(i, i) += c; X(j, j) += c; X(i, j) -= c; X(j, i) -= c;
  };
  auto add2_mass = [](Eigen::MatrixXd& X, int i, int j, double c) {  // c/6 [2 1; 1 2] on (i, j)
    X(i, i) += 2.0 * c / 6.0; X(j, j) += 2.0 * c / 6.0; X(i, j) += c / 6.0; X(j, i) += c / 6.0;
  };
  // Axial (u1 = 0, u2 = 6) and torsion (tx1 = 3, tx2 = 9).
  add2(em.K, 0, 6, E * A / L);
  add2(em.K, 3, 9, G * It / L);
  add2_mass(em.M, 0, 6, rho * A * L);
  add2_mass(em.M, 3, 9, rho * (Iy + Iz) * L);
  // Bending, Hermite cubics. In the x-y plane (v, theta_z: 1, 5, 7, 11) with EIz, and in the x-z plane
  // (w, theta_y: 2, 4, 8, 10) with EIy, where theta_y = -w' flips the sign of the rotation terms.
  const double L2 = L * L;
  Eigen::Matrix4d kb, mb;
  kb << 12, 6 * L, -12, 6 * L,
        6 * L, 4 * L2, -6 * L, 2 * L2,
        -12, -6 * L, 12, -6 * L,
        6 * L, 2 * L2, -6 * L, 4 * L2;
  mb << 156, 22 * L, 54, -13 * L,
        22 * L, 4 * L2, 13 * L, -3 * L2,
        54, 13 * L, 156, -22 * L,
        -13 * L, -3 * L2, -22 * L, 4 * L2;
  const Eigen::Vector4d flip(1, -1, 1, -1);
  const int xy[4] = {1, 5, 7, 11}, xz[4] = {2, 4, 8, 10};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      em.K(xy[i], xy[j]) += E * Iz / (L2 * L) * kb(i, j);
      em.M(xy[i], xy[j]) += rho * A * L / 420.0 * mb(i, j);
      em.K(xz[i], xz[j]) += E * Iy / (L2 * L) * kb(i, j) * flip(i) * flip(j);
      em.M(xz[i], xz[j]) += rho * A * L / 420.0 * mb(i, j) * flip(i) * flip(j);
    }
  return em;
}

Eigen::Matrix3d beam_axes(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, const Eigen::Vector3d& orientation) {
  const Eigen::Vector3d ex = (xb - xa).normalized();
  Eigen::Vector3d v = orientation;
  if (v.norm() == 0.0) {
    v = Eigen::Vector3d::UnitZ();
    if (ex.cross(v).norm() < kParallelSine) v = Eigen::Vector3d::UnitX();
  }
  const Eigen::Vector3d ey = (v - v.dot(ex) * ex).normalized();
  const Eigen::Vector3d ez = ex.cross(ey);
  Eigen::Matrix3d R;
  R.row(0) = ex.transpose();
  R.row(1) = ey.transpose();
  R.row(2) = ez.transpose();
  return R;
}

ElementMatrices beam_global(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, const Eigen::Vector3d& orientation,
                            double E, double G, double rho, double A, double Iy, double Iz, double It) {
  const double L = (xb - xa).norm();
  ElementMatrices loc = beam_local(L, E, G, rho, A, Iy, Iz, It);
  const Eigen::Matrix3d R = beam_axes(xa, xb, orientation);
  Eigen::MatrixXd T = Eigen::MatrixXd::Zero(12, 12);
  for (int k = 0; k < 4; ++k) T.block<3, 3>(3 * k, 3 * k) = R;
  ElementMatrices g;
  g.K = T.transpose() * loc.K * T;
  g.M = T.transpose() * loc.M * T;
  return g;
}

ElementMatrices link_global(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, double E, double rho, double A) {
  const Eigen::Vector3d d = xb - xa;
  const double L = d.norm();
  const Eigen::Vector3d e = d / L;
  const Eigen::Matrix3d P = e * e.transpose();
  Eigen::Matrix2d k2, m2;
  k2 << 1, -1, -1, 1;
  m2 << 2, 1, 1, 2;
  ElementMatrices g;
  g.K = Eigen::MatrixXd(6, 6);
  g.M = Eigen::MatrixXd(6, 6);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      g.K.block<3, 3>(3 * i, 3 * j) = E * A / L * k2(i, j) * P;
      g.M.block<3, 3>(3 * i, 3 * j) = rho * A * L / 6.0 * m2(i, j) * P;
    }
  return g;
}

}  // namespace hil::model::fem
