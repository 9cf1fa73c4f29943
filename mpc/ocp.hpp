#pragma once
// The paper's optimal control problems on the implicit midpoint grid, condensed over the inputs and
// written in the modal basis of the (Rayleigh-damped) structure.
//
// Problem (paper, eq. (lqrocp) and (phocp), discretised as in docs/mpc.md, "The problem solved, exactly"):
//   N steps of h, inputs u_k held over [t_k, t_k+1), x_{k+1} = x_k + h (A x_{k+1/2} + B u_k),
//   x_{k+1/2} = (x_k + x_{k+1}) / 2, box |u_i| <= u_max_i, and one of the costs
//     quadratic:        J = h sum_k ( x_{k+1/2}^T W x_{k+1/2} + mu |u_k|^2 )
//     supplied energy:  J = h sum_k ( x_{k+1/2}^T W x_{k+1/2} + u_k^T y_{k+1/2} )
//                         = H(x_N) - H(x_0) + h sum_k ( x_{k+1/2}^T W x_{k+1/2} + |R^1/2 Q x_{k+1/2}|^2 ),
//   the second line by the exact discrete energy balance of the midpoint rule. Both are convex
//   bound-constrained linear least-squares problems in the inputs.
//
// Why modal: for Rayleigh damping D = a M + b K the generalised eigenvectors K v = w^2 M v (M-normalised,
// V^T M V = I) diagonalise M, D and K at once. The coordinates eta_dot = V^T p, eta = V^T M q are an exact
// change of coordinates of the full model (every mode is kept; this is not a reduction). In them the
// dynamics are n_dof independent 2x2 systems driven by the modal forces Phi u, Phi = V^T F_u, and W = Q,
// R and the terminal H are diagonal; the top-storey weight is diagonal-free but of low rank. A forward
// simulation plus an adjoint sweep (the gradient, or a Hessian-vector product) then costs
// O(N n_dof m) instead of O(N n_dof^2).
//
// ModalOcp is prepared once per (model, weight, cost, h, N) and is then immutable: everything that does
// not depend on the initial state (modal basis, 2x2 step matrices, the diagonal blocks of the Hessian used
// as preconditioner) is computed in the constructor. The decision variables are the scaled inputs
// v = u / u_max in [-1, 1], stored as an m x N matrix (column k = step k), column-major flattened.
//
// Explicit form (small problems, e.g. the MPC's N = 50 x 28 inputs): the Hessian H of J in v does not depend
// on x0 and the gradient at v = 0 is linear in the modal x0, g0 = G z0. When m N <= spec.explicit_max_variables
// the constructor also forms H (one Hessian product per variable), its inverse, and the unconstrained
// minimiser's gain K = -H^-1 G, so that v_unc = K z0 costs one (m N) x (2 n_dof) product. OcpSolver then
// solves the box problem by a primal-dual active-set method on these matrices (see ocp_solver.hpp).
//
// Actuator force lag (OcpSpec::actuator_time_constants_s; docs/mpc.md, "Cylinder dynamics and command
// delay"): with ideal actuators (empty, or every time constant 0) the force that acts over step k is the
// command u_k, the paper's problem, computed by exactly the code it always was. Otherwise each input is a
// cylinder whose force follows tau_i f' = u - f, sampled as cylinder_sim and plant_sim apply it (the force
// reached at the end of the period, held over the period): the force acting over step k is
//     f_k = a_i f_{k-1} + (1 - a_i) u_k,   a_i = exp(-h / tau_i)   (tau_i = 0: a_i = 0, f_k = u_k),
// from the initial force f_{-1} (the cylinders' measured force; argument force0_N, zero when empty). The
// decision variables stay the m N commands u_k; the lag is a first-order filter of them folded into the
// condensed input-to-state map (one O(m N) forward recursion before the modal sweep and its transpose after
// the adjoint sweep), and f_{-1} is an affine offset like x0 (in the explicit form the gains act on
// (z0, f_{-1}); the diagonal Hessian blocks are those of the filtered inputs). The dynamics are driven by f,
// so the supplied energy of the cost is h sum f_k^T y_{k+1/2}, that of the force that acts, and the
// least-squares form above holds with f in place of u. The quadratic cost's mu |u_k|^2 stays on the command.
// Limits: f_k is a convex combination of f_{k-1} and u_k (0 <= a_i < 1), so a boxed command keeps a force
// that starts in the box, |f_{-1,i}| <= u_max_i, in the box at every step; the box on u is the only constraint.
//
// Smoothing terms (docs/mpc.md, "Smooth inputs"; both off by default, and then the code path and every number
// are the paper's problem's bit for bit):
//   * OcpSpec::supply_form = kDifference (pH cost only): the supplied energy in its difference representation
//     (Sarkar, Singh, Schaller, Worthmann, IEEE L-CSS 9, 2025): the stage cost of step k is
//     H(x_{k+1}) - H(x_k) + h |R^1/2 Q x_k|^2, the dissipation sampled at the grid state x_k instead of the
//     midpoint, so J = H(x_N) - H(x_0) + h sum_{k<N} (x_{k+1/2}^T W x_{k+1/2} + |R^1/2 Q x_k|^2). The
//     midpoint form is blind to the odd-even state x_k ~ (-1)^k xi (its midpoints vanish); this one is not.
//   * OcpSpec::input_rate_weight_J = rho > 0: + rho sum_{k<N} sum_i ((u_k,i - u_k-1,i) / u_max_i)^2, on the
//     commands, with u_-1 the previous command (argument previous_command_N, zero when empty).
//   * OcpSpec::input_acceleration_weight_J = rho2 > 0: + rho2 sum_{k<N-1} sum_i ((u_k+1,i - 2 u_k,i + u_k-1,i)
//     / u_max_i)^2, the second difference (u_-1 as above): it charges an odd-even component 4x more than the
//     rate term does, a ramp not at all.
//
// Persistent load (docs/mpc.md, "Persistent loads"; OcpSpec::load_prediction, off by default, and then every
// number is the paper's problem's bit for bit): the prediction takes a constant generalised force f (n_dof, N, on
// the momentum equation: x' = (J - R) Q x + B u + [f; 0], midpoint rule as the inputs), the argument load_N. Its
// loaded equilibrium is x* = (0, K^-1 f) (at rest; a fixed point of the midpoint step too), and x~ = x - x* obeys
// the unloaded model: the shifted system is port-Hamiltonian with the same J, R, Q, B, its energy is
// H(x - x*) (the energy about the loaded equilibrium) and its output y~ = B^T Q x~ = y (p* = 0), so the
// actuators' supplied energy is unchanged: h sum u_k^T y_{k+1/2} = H(x~_N) - H(x~_0) + h sum |R^1/2 Q x~|^2
// exactly on the grid (the load's own work f^T (q_N - q_0) is not the actuators'). Two references
// (OcpSpec::load_reference):
//   * kZero: the cost as stated, h sum (x^T W x + u^T y) (or + mu |u|^2) on the loaded prediction: the state
//     weight about x = 0 (the unloaded shape), so the plan holds the structure against the load (holding costs
//     no supplied energy: y = 0 at rest); by the identity above it equals the unloaded problem's cost from x~_0
//     plus a term linear in the shifted midpoint states, 2 h sum x*^T W x~_{k+1/2}, plus N h x*^T W x*;
//   * kLoadedEquilibrium: the paper's cost of the shifted system, h sum ((x - x*)^T W (x - x*) + u^T y): the
//     energy measured about the loaded equilibrium, the unloaded problem from x~_0 = x0 - x*. It damps about
//     the loaded shape and does not fight the load.
// load_residual() is the load estimate of one observed step (the controller's load observer, mpc_controller.hpp).

#include <string>

#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"

namespace hil::mpc {

// The state weight W of the cost term x^T W x.
struct StateWeight {
  enum class Kind {
    kZero,         // W = 0
    kHamiltonian,  // W = Q: x^T W x = 2 H(x) = qdot^T M qdot + q^T K q
    kDofSubset,    // x^T W x = qdot_S^T M_SS qdot_S + q_S^T K_SS q_S, S = dofs (e.g. the top storey's DOFs)
    kStateBlocks,  // x^T W x = p^T Wp p + q^T Wq q, Wp and Wq given (symmetric positive semidefinite, n_dof x n_dof)
  };
  Kind kind = Kind::kHamiltonian;
  std::vector<int> dofs;  // S, for kDofSubset (0-based DOF indices)
  Eigen::MatrixXd Wp, Wq; // for kStateBlocks, in physical units of x = (p, q)

  static StateWeight zero() { return {Kind::kZero, {}, {}, {}}; }
  static StateWeight hamiltonian() { return {Kind::kHamiltonian, {}, {}, {}}; }
  static StateWeight dof_subset(std::vector<int> dofs) { return {Kind::kDofSubset, std::move(dofs), {}, {}}; }
  static StateWeight state_blocks(Eigen::MatrixXd Wp, Eigen::MatrixXd Wq) {
    return {Kind::kStateBlocks, {}, std::move(Wp), std::move(Wq)};
  }
};

enum class ControlCost {
  kSuppliedEnergy,  // the paper's pH cost u^T y
  kQuadratic,       // mu |u|^2
};

// How the pH cost's supplied energy is written on the grid (see the header's prose).
// What the state weight and the terminal energy are measured about under a predicted load (the header's prose).
enum class LoadReference {
  kZero,               // x = 0: the cost as stated on the loaded prediction (the plan holds against the load)
  kLoadedEquilibrium,  // x* = (0, K^-1 f): the shifted pH system's cost (the plan damps about the loaded shape)
};

enum class SupplyForm {
  kMidpoint,    // h sum u_k^T y_{k+1/2}: the paper's (dissipation at the midpoints)
  kDifference,  // sum H(x_{k+1}) - H(x_k) + h |R^1/2 Q x_k|^2 (dissipation at the grid points)
};

struct OcpSpec {
  double h_s = 1.0 / 300.0;  // step of the midpoint grid
  int n_steps = 300;         // N; the horizon is T = N h
  StateWeight weight = StateWeight::hamiltonian();
  ControlCost cost = ControlCost::kSuppliedEnergy;
  double mu = 0.0;           // quadratic cost weight, J / (N^2 s); only for kQuadratic, must be > 0 there
  // Prepare the explicit H, H^-1 and K when m N is at most this (0: never). 2400 variables take 3 x 46 MB.
  int explicit_max_variables = 2400;
  // First-order force lag per input (see the header's prose), s, each finite and >= 0. Empty or all zero:
  // ideal actuators, the force acting over step k is u_k (the paper's problem, unchanged).
  std::vector<double> actuator_time_constants_s{};
  // Smoothing terms (header's prose); the defaults are the paper's problem.
  SupplyForm supply_form = SupplyForm::kMidpoint;  // kDifference: only with kSuppliedEnergy
  double input_rate_weight_J = 0.0;  // rho >= 0, J per (step change / u_max)^2 per input
  double input_acceleration_weight_J = 0.0;  // rho2 >= 0, J per (second difference / u_max)^2 per input
  // A constant load in the prediction (header's prose): the calls' load_N is accepted (and its gains are
  // prepared in the explicit form) only with this on; off: the paper's problem.
  bool load_prediction = false;
  LoadReference load_reference = LoadReference::kZero;
};

// Relative size of the off-diagonal part of V^T D V above which the model is rejected as not classically
// (Rayleigh-like) damped: the modal solver would no longer be exact.
inline constexpr double kModalDampingTolerance = 1e-8;

class ModalOcp final {
 public:
  // Prepares the problem. Throws std::invalid_argument when the model is not classically damped (D not
  // diagonal in the modal basis), when u_max is not positive and finite, when mu <= 0 for the quadratic
  // cost, or when a weighted DOF is out of range.
  ModalOcp(const hil::model::PhModel& model, const OcpSpec& spec);
  // Not thread-safe: objective() and hessian_times() share a workspace; use one ModalOcp per thread.
  ModalOcp(const ModalOcp&) = delete;
  ModalOcp& operator=(const ModalOcp&) = delete;

  int n_steps() const { return spec_.n_steps; }
  int n_inputs() const { return static_cast<int>(u_max_.size()); }
  int n_modes() const { return static_cast<int>(omega2_.size()); }
  int n_variables() const { return n_inputs() * n_steps(); }
  const OcpSpec& spec() const { return spec_; }
  const Eigen::VectorXd& u_max() const { return u_max_; }
  // True when some actuator has a force lag (a time constant > 0).
  bool has_actuator_lag() const { return lag_; }
  // a_i = exp(-h / tau_i) per input (all 0 for ideal actuators).
  const Eigen::VectorXd& lag_factors() const { return lag_a_; }

  // The forces that act over the N steps (m x N, N) for commands u = u_max .* v from the initial force
  // force0_N (m, N; empty = zero): the lag recursion above; = u for ideal actuators.
  Eigen::MatrixXd acting_forces(const Eigen::MatrixXd& v, const Eigen::VectorXd& force0_N = Eigen::VectorXd()) const;
  // The midpoint model driven by given acting forces (m x d, N, one column per step, held over the step)
  // from physical x0: the physical state after those d steps (x0 itself for d = 0). For the command delay:
  // the state at which the first free command starts to act.
  // load_N (n_dof, N; empty = none): the constant load of the header's prose added over every step.
  Eigen::VectorXd simulate(const Eigen::VectorXd& x0, const Eigen::MatrixXd& forces_N,
                           const Eigen::VectorXd& load_N = Eigen::VectorXd()) const;
  // The loaded equilibrium x* = (0, K^-1 f) of a load f (n_dof, N), physical (n_state). Throws for a mode of zero
  // stiffness or a wrong length.
  Eigen::VectorXd loaded_equilibrium(const Eigen::VectorXd& load_N) const;
  // The load of one observed step: the generalised force f (n_dof, N) that closes the momentum equation of the
  // midpoint step from x0 to x1 under the acting forces force_N (m, N) held over the step,
  //   f = (p1 - p0) / h + K q_{1/2} + D M^-1 p_{1/2} - F_u force_N,
  // exact for a step of this model under a constant load (simulate(x0, force, f) -> x1 gives f back); for a
  // real structure the period's mean load plus the midpoint rule's error on the step.
  Eigen::VectorXd load_residual(const Eigen::VectorXd& x0, const Eigen::VectorXd& force_N,
                                const Eigen::VectorXd& x1) const;

  // Modal coordinates of a physical state x = (p, q): (eta_dot, eta) stacked as [a; b].
  Eigen::VectorXd to_modal(const Eigen::VectorXd& x) const;
  // Physical state from modal coordinates.
  Eigen::VectorXd from_modal(const Eigen::VectorXd& z) const;

  // H(x) = 1/2 x^T Q x, evaluated in modal coordinates.
  double energy(const Eigen::VectorXd& x) const;

  // The cost J(u) of the problem for inputs u = u_max .* v (v: m x N) from physical initial state x0 (and,
  // with a force lag, the initial force force0_N; empty = zero; ignored for ideal actuators), and its
  // gradient with respect to v (if grad != nullptr, resized to m x N).
  // previous_command_N: u_-1 of the input-rate term (m, N; empty = zero; ignored when rho = 0).
  // load_N: the predicted constant load (n_dof, N; empty = none; needs OcpSpec::load_prediction), the cost
  // measured as OcpSpec::load_reference says.
  double objective(const Eigen::VectorXd& x0, const Eigen::MatrixXd& v, Eigen::MatrixXd* grad = nullptr,
                   const Eigen::VectorXd& force0_N = Eigen::VectorXd(),
                   const Eigen::VectorXd& previous_command_N = Eigen::VectorXd(),
                   const Eigen::VectorXd& load_N = Eigen::VectorXd()) const;
  // True when a smoothing term is on (supply_form kDifference or rho > 0).
  bool has_smoothing() const { return grid_dissipation_ || rate_weight_ > 0.0 || accel_weight_ > 0.0; }

  // The Hessian of J with respect to v times s (m x N), into hs. Costs one forward and one adjoint sweep.
  void hessian_times(const Eigen::MatrixXd& s, Eigen::MatrixXd* hs) const;

  // The m x m diagonal block of the Hessian belonging to step k (it depends only on N - k).
  const Eigen::MatrixXd& hessian_block(int k) const { return diag_blocks_[static_cast<size_t>(n_steps() - k - 1)]; }

  // Explicit form (see the header's prose); has_explicit_form() false: the accessors throw std::logic_error.
  bool has_explicit_form() const { return explicit_hessian_.size() > 0; }
  const Eigen::MatrixXd& explicit_hessian() const;          // H, (m N) x (m N), in v
  const Eigen::MatrixXd& explicit_hessian_inverse() const;  // H^-1 (inputs with no effect get a unit diagonal)
  // The unconstrained minimiser of J over v (no box) from physical x0 (and initial force force0_N, as in
  // objective()), into v_unc (m N, column-major).
  void unconstrained_minimiser(const Eigen::VectorXd& x0, Eigen::VectorXd* v_unc,
                               const Eigen::VectorXd& force0_N = Eigen::VectorXd(),
                               const Eigen::VectorXd& previous_command_N = Eigen::VectorXd(),
                               const Eigen::VectorXd& load_N = Eigen::VectorXd()) const;
  // The gradient of J at v = 0 from physical x0 (and force0_N, previous_command_N) (m N): H v + g0 is the
  // gradient at any v.
  void gradient_at_zero(const Eigen::VectorXd& x0, Eigen::VectorXd* g0,
                        const Eigen::VectorXd& force0_N = Eigen::VectorXd(),
                        const Eigen::VectorXd& previous_command_N = Eigen::VectorXd(),
                        const Eigen::VectorXd& load_N = Eigen::VectorXd()) const;
  // Wall time the explicit form took to prepare (0 if not prepared), s.
  double explicit_prepare_s() const { return explicit_prepare_s_; }

  // The continuous adjoint of the paper's optimality system (eq. (OC_2)) recovered from the discrete one
  // at the grid points, in physical coordinates: lambda_k (n_state x (N+1)) for inputs v from x0.
  // Convention as in the paper: lambda' = -QBu - 2Wx + Q(J+R) lambda, lambda(T) = 0 for the pH cost in
  // the paper's form, switching function s = B^T (Q x + lambda). The paper's cost only: throws
  // std::logic_error when a smoothing term is on.
  Eigen::MatrixXd adjoint_trajectory(const Eigen::VectorXd& x0, const Eigen::MatrixXd& v) const;

  // The physical W of x^T W x (n_state x n_state), for documentation, tests and the Ipopt reference.
  Eigen::MatrixXd physical_weight() const { return W_physical_; }

 private:
  // Forward simulation from modal state (a0, b0) under w = Phi_s v (with a lag: Phi_s f, f the filtered
  // scaled forces from force0, scaled by u_max; nullptr = zero), then (if grad) the adjoint sweep.
  // constant_terms: include the -H(x0) offset of the supplied-energy cost.
  // prev: the scaled previous command u_-1 / u_max of the rate term (nullptr = zero).
  // lin_b: a linear term sum_k lin_b^T b_{k+1/2} on the modal midpoint displacements (nullptr = none; the load's
  // kZero reference).
  double sweep(const Eigen::VectorXd& a0, const Eigen::VectorXd& b0, const Eigen::MatrixXd& v,
               bool constant_terms, Eigen::MatrixXd* grad, const Eigen::VectorXd* force0 = nullptr,
               const Eigen::VectorXd* prev = nullptr, const Eigen::VectorXd* lin_b = nullptr) const;
  // The modal load g = V^T f (n_modes) of load_N (n_dof); checks the length and OcpSpec::load_prediction.
  Eigen::VectorXd modal_load(const Eigen::VectorXd& load_N) const;
  // For a modal load g: the shifted modal start b~0 = b0 - g / w^2 (a is unshifted), and with the kZero reference
  // the linear term lin_b = 2 S_b b* and the constant N b*^T S_b b* (S_b: the stage weight on b, b* = g / w^2).
  struct LoadShift {
    Eigen::VectorXd b_star, lin_b;
    double constant = 0.0;
    bool linear = false;
  };
  LoadShift load_shift(const Eigen::VectorXd& g) const;
  // The scaled previous command (empty: zero); checks the length.
  Eigen::VectorXd scaled_previous(const Eigen::VectorXd& previous_command_N) const;
  // The smoothing terms' additions to a diagonal Hessian block with L remaining steps.
  void add_smoothing_to_block(int L, Eigen::MatrixXd* blk) const;
  // The scaled initial force f_{-1} / u_max (m) from force0_N (empty: zero); checks the length.
  Eigen::VectorXd scaled_force0(const Eigen::VectorXd& force0_N) const;
  // The lag recursion on scaled forces: F_k = a F_{k-1} + (1 - a) v_k from force0 (nullptr: zero).
  void filter_forces(const Eigen::MatrixXd& v, const Eigen::VectorXd* force0, Eigen::MatrixXd* F) const;
  void prepare_lag_blocks();

  struct Workspace {
    Eigen::MatrixXd w, Am, Bm, Ga, Gb, PaA, PbB, F, Ag;
    Eigen::VectorXd a, b;
  };
  mutable Workspace workspace_;  // makes objective() and hessian_times() not thread-safe

  OcpSpec spec_;
  Eigen::VectorXd u_max_;
  Eigen::MatrixXd V_;        // n_dof x n_modes, V^T M V = I
  Eigen::MatrixXd VtM_;      // V^T M
  Eigen::VectorXd omega2_;   // w_i^2
  Eigen::VectorXd damping_;  // d_i = (V^T D V)_ii
  Eigen::MatrixXd phi_s_;    // V^T F_u diag(u_max): n_modes x m
  // Midpoint step per mode: z_mid = C z_k + c w_k, z_{k+1} = 2 z_mid - z_k, z = (a, b).
  Eigen::ArrayXd c11_, c12_, c21_, c22_, cm1_, cm2_;
  // Stage weight h (z_mid^T S z_mid): diagonal parts on a and b, low-rank parts |Pa a|^2 + |Pb b|^2.
  Eigen::ArrayXd stage_a_, stage_b_;
  Eigen::MatrixXd Pa_, Pb_;  // rank x n_modes (empty if none)
  bool terminal_energy_ = false;  // + H(x_N) - H(x_0) (supplied-energy cost)
  Eigen::ArrayXd input_scale_;    // mu h u_max_i^2
  std::vector<Eigen::MatrixXd> diag_blocks_;  // index L-1 for L = N - k remaining steps
  Eigen::MatrixXd W_physical_;
  void prepare_explicit_form();
  Eigen::MatrixXd explicit_hessian_, explicit_hessian_inverse_;
  Eigen::MatrixXd unconstrained_gain_;  // K: (m N) x (2 n_modes), on modal z0
  Eigen::MatrixXd gradient_gain_;       // G: (m N) x (2 n_modes), g0 = G z0
  // With a lag: the same gains on the scaled initial force f_{-1} / u_max ((m N) x m).
  Eigen::MatrixXd unconstrained_force_gain_, gradient_force_gain_;
  // With load_prediction: the same gains on the modal load g ((m N) x n_modes).
  Eigen::MatrixXd unconstrained_load_gain_, gradient_load_gain_;
  bool lag_ = false;
  Eigen::VectorXd lag_a_;    // a_i = exp(-h / tau_i)
  Eigen::ArrayXd lag_b_;     // 1 - a_i
  double explicit_prepare_s_ = 0.0;
  bool grid_dissipation_ = false;  // supply_form kDifference
  Eigen::ArrayXd grid_a_;          // h d_i: the grid-point dissipation weight on a
  double rate_weight_ = 0.0;       // rho
  double accel_weight_ = 0.0;      // rho2
  bool uses_previous() const { return rate_weight_ > 0.0 || accel_weight_ > 0.0; }
};

}  // namespace hil::mpc
