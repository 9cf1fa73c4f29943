#pragma once
// Element matrices of the building model, in global axes, as ph_fem builds them
// (docs/paper-6storey.md, "Element matrices as ph_fem builds them"):
//
//   beam: the 3D Euler-Bernoulli frame element, 12 x 12 over (node a: ux uy uz rx ry rz, node b: ...):
//         axial EA/L, St. Venant torsion G It/L, bending about both local axes with Hermite cubics;
//         consistent mass with axial and bending mass from rho A, torsional (polar) inertia
//         rho (Iy + Iz) L/6 [2 1; 1 2], no rotary inertia in bending.
//   link: the axial bar, 6 x 6 over (node a: ux uy uz, node b: ...): stiffness EA/L e e^T, consistent
//         axial-only mass rho A L/6 [2 1; 1 2] (x) e e^T along the unit vector e (no transverse inertia).
//
// Local axes of a beam: x along a -> b; y is the orientation vector with its x part removed (default
// orientation global z, or global x for elements within kParallelSine of z); z = x cross y. Iy is about
// the local y axis (bending in the local x-z plane), Iz about local z.

#include <Eigen/Dense>

namespace hil::model::fem {

inline constexpr double kMinElementLength_m = 1e-9;
// An orientation (or default) vector counts as parallel to the axis when the sine of their angle is below this.
inline constexpr double kMinOrientationSine = 1e-6;
inline constexpr double kParallelSine = 1e-3;

struct ElementMatrices {
  Eigen::MatrixXd K;
  Eigen::MatrixXd M;
};

// Local stiffness and mass of the frame element (local DOF order u1 v1 w1 tx1 ty1 tz1 u2 ... tz2).
ElementMatrices beam_local(double L_m, double E_Pa, double G_Pa, double rho_kg_m3, double A_m2, double Iy_m4,
                           double Iz_m4, double It_m4);
// Rotation whose rows are the local x, y, z axes in global coordinates. orientation = 0 selects the default.
Eigen::Matrix3d beam_axes(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, const Eigen::Vector3d& orientation);
ElementMatrices beam_global(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, const Eigen::Vector3d& orientation,
                            double E_Pa, double G_Pa, double rho_kg_m3, double A_m2, double Iy_m4, double Iz_m4,
                            double It_m4);
ElementMatrices link_global(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, double E_Pa, double rho_kg_m3,
                            double A_m2);

}  // namespace hil::model::fem
