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
  Eigen::MatrixXd Phi, MPhi;  // modal: q = Phi eta, p = M Phi v (state() uses these two n_dof blocks of T)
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
