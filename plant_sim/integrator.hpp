#pragma once
// PlantIntegrator: the continuous-time plant, x' = (J - R) Q x + B u + [P; 0] s(t), integrated by SUNDIALS
// CVODES (variable-order BDF, Newton iteration with a direct linear solver) with the actuator forces u held
// constant between calls of set_forces(), and the energy account integrated as three QUADRATURE states
// (CVodeQuadInit, error-controlled like the state):
//
//   supplied_J   = int u^T y dt,          y = B^T Q x          (actuators; paper eq. (2.2))
//   dissipated_J = int |R^1/2 Q x|^2 dt                         (Rayleigh damping)
//   external_J   = int f_ext^T q' dt                            (wind and gust loads, plant_sim/loads.hpp)
//
// so that H(x(t)) + dissipated_J - supplied_J - external_J = H(x(0)) up to the integration tolerance.
//
// Coordinates. The linear system is integrated in one of two exactly equivalent coordinate systems:
//  - kModal: when the damping is classical (Phi^T D Phi diagonal for the M-orthonormal modes Phi of
//    K phi = w^2 M phi, which Rayleigh damping D = a M + b K guarantees), x = T z with z = (v_1, eta_1,
//    v_2, eta_2, ...), q = Phi eta, p = M Phi v. ALL modes are kept (no truncation): this is a change of
//    variables, not a reduction. The Newton matrix I - gamma J is then block diagonal (2x2 blocks): with
//    fast_kernels (the default) the block-diagonal direct solver of plant_sim/fast_kernels.hpp inverts it
//    exactly in O(n), else CVODES' band solver (SUNLinSol_Band, bandwidth 1) factorises it; the right-hand
//    side costs O(n (1 + m)).
//  - kPhysical: x = (p, q) itself, with the dense direct solver (SUNLinSol_Dense) and the constant dense
//    Jacobian A. Used for non-classical damping, and selectable to cross-check the modal path.
// kAuto picks kModal when the damping check passes, else kPhysical.
//
// Forces are piecewise constant: every change restarts the BDF history at the switching time
// (CVodeReInit), because a multistep method must not step across a discontinuity of the right-hand side.
// CVODES never steps past the hold horizon (hold_forces_until(), the next control tick in PlantLoop; without
// one, the requested time): CVodeSetStopTime. Output times inside the horizon are interpolated (CV_NORMAL)
// when interpolate_outputs is set (the default), else CVODES stops at each of them (the old configuration).
// The defaults (rtol 3e-8, atol fraction 3e-9) close the tower's energy account to about 4e-8 of H0 with
// forces changing every 10 ms, 5e-7 with forces changing every 1 ms (docs/plant_sim.md, "Where the time went (profile) and what changed"; bound 1e-6).
//
// Lifecycle: construct (validates the model, factorises once), reset(x0) (optional; the model's x0 is the
// default), then any sequence of set_forces() and advance_to(t) with non-decreasing t. Not copyable.
// Errors: std::invalid_argument for bad arguments (wrong length, non-finite value, time going backwards),
// std::runtime_error when CVODES fails (the message carries its return flag and the time).
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"
#include "plant_sim/loads.hpp"

namespace hil::plant {

namespace detail {
struct PlantCore;
struct OutputMap;
class IntegrationMethod;
}  // namespace detail

enum class Coordinates { kAuto, kPhysical, kModal };
const char* coordinates_name(Coordinates c);

// kCvodes: the SUNDIALS integration described above (the default, and the reference).
// kModalExact: a fast alternative for classically damped models without SUNDIALS: every mode is propagated by
//   the exact exponential of its 3x3 augmented matrix [[-c, -w^2, g], [1, 0, 0], [0, 0, 0]] (g = the mode's
//   force, held over the step); supplied and external work are exact (g_u,i * delta eta_i, since eta' = v), and
//   the dissipated energy follows from each mode's exact balance (g_i delta eta_i - delta H_i), so the account
//   closes to round-off BY CONSTRUCTION (no independent check: use kCvodes for that). External loads are held
//   at their value at the middle of each advance_to() interval (second order in the sensor period). About
//   100x cheaper than kCvodes under per-tick force changes; tests check it against kCvodes.
// kArkode: SUNDIALS ARKODE, ARKStep ImEx additive Runge-Kutta (ARK4(3)6L[2]SA or ARK5(4)8L[2]SA, Kennedy &
//   Carpenter): the linear stiff state equation implicitly (ESDIRK, L-stable, stiffly accurate, linearly implicit
//   with the constant Jacobian: ARKStepSetLinear, one linear solve per stage, band direct solver), the three
//   energy quadratures as extra state components in the explicit part (they do not feed back), error-controlled
//   like the state. A one-step method: a force change costs a reset, not a climb from order 1.
enum class Method { kCvodes, kArkode, kModalExact };
const char* method_name(Method m);

struct IntegratorOptions {
  // Relative tolerance for the state and the quadratures (CVODES or ARKODE).
  double relative_tolerance = 3e-8;
  // Absolute tolerances are set in the energy norm: a component may err by absolute_tolerance_fraction
  // times the amplitude that would hold the reference energy (max(H(x0), energy_floor_J)) in it.
  double absolute_tolerance_fraction = 3e-9;
  double energy_floor_J = 1.0;
  Coordinates coordinates = Coordinates::kAuto;
  Method method = Method::kCvodes;
  // Classical-damping test for kAuto/kModal: |(Phi^T D Phi)_ij| <= tol sqrt(c_ii c_jj) for i != j.
  double modal_damping_tolerance = 1e-8;
  long max_steps_per_call = 1000000;
  // true: CVODES stops only where the forces may change (the horizon given to hold_forces_until(), else the
  // requested time) and the outputs in between are its interpolant (CV_NORMAL, CVodeGetDky of the Nordsieck
  // history); false: it stops exactly at every advance_to() time (the old configuration).
  bool interpolate_outputs = true;
  // true: the optimised vector kernels and the block-diagonal direct solver of plant_sim/fast_kernels.hpp
  // (modal coordinates); false: SUNDIALS' own serial vector and band solver (the old configuration).
  bool fast_kernels = true;
  // Largest BDF order (1..5) for kCvodes; the ARK order (4 or 5) for kArkode.
  int max_order = 5;
};

struct IntegratorStats {
  long steps = 0;
  long rhs_evaluations = 0;
  long linear_solver_setups = 0;
  long restarts = 0;
  long nonlinear_iterations = 0;
  long error_test_failures = 0;
  long jacobian_evaluations = 0;
};

// The facade: validates every call and owns the plant's equations in the chosen coordinates and ONE integration
// method, made by Method (plant_sim/integrator_method.hpp: the interface; integrator_cvodes.cpp,
// integrator_arkode.cpp, integrator_modal.cpp: one implementation each).
class PlantIntegrator final {
 public:
  PlantIntegrator(const model::PhModel& model, IntegratorOptions options = {},
                  std::vector<std::shared_ptr<const ExternalLoad>> loads = {});
  ~PlantIntegrator();
  PlantIntegrator(const PlantIntegrator&) = delete;
  PlantIntegrator& operator=(const PlantIntegrator&) = delete;

  // Restarts at time t0_s from state x0 (n_state) with zero energy account and zero forces.
  void reset(const Eigen::VectorXd& x0, double t0_s = 0.0);
  // Holds u_N (n_inputs) from the current time on. Not checked against the actuator limits (that is the
  // job of plant_sim/force_input.hpp); must be finite and of length n_inputs.
  void set_forces(const Eigen::VectorXd& u_N);
  // A promise that the forces stay as they are until t_s (the next control tick): advance_to() may then step
  // past intermediate output times and interpolate (IntegratorOptions::interpolate_outputs). A set_forces()
  // with other forces before t_s is still handled correctly (a restart from the interpolated state).
  void hold_forces_until(double t_s);
  // Integrates to t_s >= time_s().
  void advance_to(double t_s);

  double time_s() const;
  Coordinates coordinates() const;
  Method method() const { return options_.method; }
  const Eigen::VectorXd& forces_N() const;
  // The state x = (p, q) in the model's coordinates (O(n^2) in modal coordinates: call at the control rate;
  // one pass over the n_dof x n_dof mode shapes and a sparse product with M, integrator_method.hpp).
  Eigen::VectorXd state() const;
  void state(Eigen::VectorXd& x) const;  // the same into x (resized), without allocating once x has its size
  // Outputs C x for a fixed matrix C (n_rows x n_state) via a map prepared once by prepare_output() (modal
  // coordinates: only the rows that read the velocities times v and those that read the displacements times
  // eta, detail::OutputMap: n_rows x n_dof for the default sensor set).
  int prepare_output(const Eigen::MatrixXd& C);
  Eigen::VectorXd output(int handle) const;
  void output(int handle, Eigen::VectorXd& y) const;  // the same into y (resized)
  // state() and output() use work space of the integrator's: do not call them from two threads at once.
  double hamiltonian_J() const;
  double supplied_J() const;
  double dissipated_J() const;
  double external_J() const;
  double initial_hamiltonian_J() const;
  // H + dissipated - supplied - external - H(x(t0)): zero up to the integration error.
  double energy_residual_J() const;
  IntegratorStats stats() const;
  const std::vector<double>& natural_frequencies_rad_s() const;

 private:
  IntegratorOptions options_;
  std::unique_ptr<detail::PlantCore> core_;
  std::unique_ptr<detail::IntegrationMethod> method_;
  std::vector<std::unique_ptr<detail::OutputMap>> output_maps_;
};

}  // namespace hil::plant
