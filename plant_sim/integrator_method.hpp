#pragma once
// The inside of PlantIntegrator (plant_sim/integrator.hpp), not part of its API: the plant's equations in the
// chosen coordinates (PlantCore) and the interface every integration method implements (IntegrationMethod),
// one implementation per Method:
//   plant_sim/integrator_cvodes.cpp  Method::kCvodes      SUNDIALS CVODES (BDF) with the energy quadratures
//   plant_sim/integrator_arkode.cpp  Method::kArkode      SUNDIALS ARKODE (ARKStep ImEx Runge-Kutta)
//   plant_sim/integrator_modal.cpp   Method::kModalExact  the exact exponential of every mode
// PlantIntegrator owns the core and one method (make_integration_method()); the facade validates every call,
// the method only integrates.
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/SparseCore>

#include "model/ph_model.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/loads.hpp"

namespace hil::plant::detail {

// The plant in the coordinates chosen at construction (constant afterwards) and the state it is at (written
// by PlantIntegrator::reset()/set_forces() and by the method's advance_to()).
struct PlantCore {
  model::PhModel model;
  std::vector<std::shared_ptr<const ExternalLoad>> loads;
  Coordinates coordinates = Coordinates::kPhysical;
  int n = 0, n_dof = 0, m = 0, n_signals = 0;

  // x = T z, z = T_inv x.
  Eigen::MatrixXd T, T_inv;
  // Modal: q = Phi eta, p = M Phi v. state() reads Phi once for q and q' = Phi v and forms p = M q' with the
  // sparse M (M_sparse, when sparse_mass: at most an eighth of M's entries are non-zero, as for every assembled
  // building) or, for a dense M, with MPhi (then kept; else freed).
  Eigen::MatrixXd Phi, MPhi;
  Eigen::SparseMatrix<double> M_sparse;
  bool sparse_mass = false;
  mutable Eigen::VectorXd qdot, acc;  // state()'s work space: q' = Phi v; eta and v side by side
  // Modal: per mode damping c_i and w_i^2; forcing maps onto the modal velocities.
  Eigen::VectorXd c, w2;
  std::vector<double> omega;
  Eigen::MatrixXd Gu, Ge;  // modal: n_dof x m / n_dof x n_signals (Phi^T F_u, Phi^T P); physical: same on p
  // Physical: M^-1, D M^-1, K, M^-1 D M^-1.
  Eigen::MatrixXd Minv, DMinv, K, Sdiss;

  // The state: z (modal or physical coordinates), the energy account (supplied, dissipated, external), time.
  Eigen::VectorXd z;
  double quad[3] = {0, 0, 0};
  double t_s = 0.0;
  double h0_J = 0.0;
  // The held forces and their forcing of the modal velocities (or of p): fu = Gu u, set by the method when it
  // (re)starts with new forces.
  Eigen::VectorXd u, fu;
  // true after reset() and after set_forces() with other forces: a method with a history restarts from z.
  bool needs_restart = true;
  // The forces are promised to stay until this time (hold_forces_until()).
  double horizon_s = 0.0;
  // Energy-norm absolute tolerances of the state components (set by reset()).
  Eigen::VectorXd abstol;

  // work = the external loads' forcing at t (Ge times the load signals).
  void load_forcing(double t) const;
  // The state equation z' = f(t, z) with the held forcing fu, and the energy quadratures' integrands.
  void rhs(double t, const double* z, double* zdot) const;
  void quadrature_rhs(double t, const double* z, double* qdot) const;

  mutable Eigen::VectorXd s, work;
};

// One output y = C x prepared by PlantIntegrator::prepare_output(). Physical coordinates: C itself. Modal
// coordinates: y = (C T) z with z = (v_1, eta_1, v_2, ...). A row of C that reads only q (a displacement, a
// stroke) has an exactly zero part on the velocities v in C T, and one that reads only p (a velocity, a stroke
// rate: q' = M^-1 p) an exactly zero part on eta, so such a row is A_v v or A_eta eta (the row's non-zero half,
// n_dof columns): the default sensor set then costs n_sensors x n_dof per output instead of n_sensors x
// n_state. A row that reads both (rows_both) keeps its whole row of C T. Every row is summed in the order and
// column blocks of Eigen's (C T) * z (the zero terms left out are exact zeros), so the outputs are the same to
// the bit as the dense product's. Column-major; evaluate() is not reentrant (its work space).
struct OutputMap {
  int n_rows = 0;
  bool modal = false;
  Eigen::MatrixXd C;  // physical coordinates
  std::vector<int> rows_v, rows_eta, rows_both;
  Eigen::MatrixXd A_v, A_eta, A_both;
  Eigen::Index block_state = 1, block_modes = 1;  // Eigen's column block of C T, in columns and in modes
  mutable Eigen::VectorXd y_v, y_eta, y_both, v, eta;  // work space

  OutputMap(const PlantCore& core, const Eigen::MatrixXd& C_physical);
  // y = C x at the core's state (y is resized to n_rows).
  void evaluate(const PlantCore& core, Eigen::VectorXd& y) const;
};

// The physical state x = (p, q) (2 n_dof) of the modal state z: one pass over Phi for q' = Phi v and q = Phi eta
// (q the same to the bit as Phi * eta), then p = M q' (round-off against (M Phi) v; for a dense M: (M Phi) v).
// x must have 2 n_dof entries. Not reentrant (core.qdot).
void modal_to_physical(const PlantCore& core, const Eigen::VectorXd& z, Eigen::VectorXd& x);

// One integration method. Lifecycle: constructed once per PlantIntegrator (after the core), then reset() after
// every PlantIntegrator::reset() (the core's state then holds the new start), then advance_to() with increasing
// times. The method advances core.z, core.quad and core.t_s; it restarts its history when core.needs_restart.
class IntegrationMethod {
 public:
  virtual ~IntegrationMethod() = default;
  // The core was reset: forget the history and count from zero (stats()).
  virtual void reset() = 0;
  // Integrates from core.t_s to t_s > core.t_s.
  virtual void advance_to(double t_s) = 0;
  // The counters since the last reset().
  virtual IntegratorStats stats() const = 0;
};

// The factory by Method. Throws std::invalid_argument when the method cannot integrate the core (kArkode and
// kModalExact need modal coordinates). options may be adjusted (kArkode: max_order 4 unless 5).
std::unique_ptr<IntegrationMethod> make_integration_method(PlantCore& core, IntegratorOptions& options);
std::unique_ptr<IntegrationMethod> make_cvodes_method(PlantCore& core, const IntegratorOptions& options);
std::unique_ptr<IntegrationMethod> make_arkode_method(PlantCore& core, IntegratorOptions& options);
std::unique_ptr<IntegrationMethod> make_modal_exact_method(PlantCore& core, const IntegratorOptions& options);

}  // namespace hil::plant::detail
