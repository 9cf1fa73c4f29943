#pragma once
// The fast solver of the condensed OCP (mpc/ocp.hpp): a bound-constrained convex QP in the scaled inputs
// v in [-1, 1]^(m N), solved by gradient projection plus preconditioned conjugate gradients on the free
// variables (the GPCG scheme of More and Toraldo, SIAM J. Optim. 1 (1991) 93-113), matrix-free:
//
//   * every Hessian-vector product is one forward and one adjoint sweep of ModalOcp, O(N n_dof m);
//   * gradient-projection steps (exact Cauchy step length along the projected gradient, then a projected
//     backtracking search) change many active bounds at once, which the bang-bang start of the
//     supplied-energy problem needs;
//   * CG on the non-binding variables is preconditioned block-Jacobi: per step k the m x m diagonal
//     Hessian block (prepared once by ModalOcp, it depends only on N - k) restricted to the free inputs of
//     step k, Cholesky-factored per CG phase;
//   * it stops on the KKT residual: the infinity norm of the projected gradient (gradient on free
//     variables, the violating sign of the gradient on variables at a bound; complementarity holds by
//     construction) below kkt_tol_rel times the energy scale max(H(x0), |J|, 1 J);
//   * it is warm-startable: any v (clipped to the box) is a valid start; for receding horizon use
//     shift_inputs() on the previous solution.
//
// Explicit form first (ModalOcp::has_explicit_form(), small problems such as the MPC's): before GPCG, a
// primal-dual active-set method (Hintermueller, Ito and Kunisch, SIAM J. Optim. 13 (2002) 865-888) on the
// prepared H^-1 and unconstrained gain K: from the active set of the start (the bounds v_start sits on; from
// a cold start the bounds the unconstrained minimiser violates), fix the active variables at their bounds and
// minimise exactly over the rest, v = v_unc + H^-1_{:,A} lambda with (H^-1)_AA lambda = v_A - v_unc,A
// (or, when more than half are active, a Cholesky of H_FF), then release the active variables whose
// multiplier has the wrong sign and add the free ones outside the box; stop when the set repeats. Each
// iteration is exact, so a settled set is the solution up to rounding. Either way the result is checked by an
// exact sweep against the same KKT test, and GPCG continues from it if the test fails (an active-set cycle,
// or the iteration limit); active-set iterations count towards max_iterations.
//
// An actuator force lag (mpc/ocp.hpp) changes nothing here: the variables are still the commands in the box,
// the initial force is one more affine offset beside x0; so is the previous command of an input-rate term
// (the smoothing terms of mpc/ocp.hpp change only H, its blocks and the offsets).
//
// Cost of a call: a few hundred Hessian products on the paper's problem from a cold start, tens from a
// warm start (GPCG). With the explicit form: one (m N) x (2 n) product, one sweep, and per active-set
// iteration one Cholesky of the smaller of (H^-1)_AA and H_FF. OcpSolver holds no state between calls; it
// is not thread-safe.

#include <string>
#include <vector>

#include <Eigen/Dense>

#include "mpc/ocp.hpp"

namespace hil::mpc {

struct OcpSolverOptions {
  double kkt_tol_rel = 1e-9;   // stop when |projected gradient|_inf <= kkt_tol_rel * energy scale (J)
  int max_iterations = 500;    // outer iterations (gradient-projection phase + CG phase)
  int max_gp_steps = 8;        // gradient-projection steps per outer iteration
  int max_cg_steps = 250;      // CG steps per outer iteration
  double cg_forcing_max = 0.1; // CG stops at |r| <= min(cg_forcing_max, |g_F| / |g_F,0|) |g_F|
  double cg_kkt_margin = 0.5;  // ... or at |r|_inf <= cg_kkt_margin * KKT tolerance
  bool use_explicit_form = true;      // the active-set method first when the ModalOcp has the explicit form
  int max_active_set_iterations = 25; // then GPCG from its (projected) result
};

struct OcpSolution {
  Eigen::MatrixXd v;           // scaled inputs u / u_max, m x N
  Eigen::MatrixXd u_N;         // inputs in N, m x N
  double objective = 0.0;      // J (see ocp.hpp), J
  double kkt_residual = 0.0;   // |projected gradient|_inf, J per unit scaled input
  double kkt_tolerance = 0.0;  // the threshold it was compared with
  int iterations = 0;          // active-set iterations + GPCG outer iterations
  int active_set_iterations = 0;
  int cg_steps = 0;
  int hessian_products = 0;    // forward+adjoint sweeps, including the gradient evaluations
  int active_bounds = 0;       // inputs at |u| = u_max at the solution
  double solve_s = 0.0;        // wall time of solve()
  double solve_cpu_s = 0.0;    // CPU time of the calling thread in solve() (robust on a loaded machine)
  bool converged = false;
  std::string status;          // "converged" or why not
};

class OcpSolver final {
 public:
  explicit OcpSolver(const ModalOcp& ocp, OcpSolverOptions options = {});
  OcpSolver(const OcpSolver&) = delete;
  OcpSolver& operator=(const OcpSolver&) = delete;

  // Solves from physical initial state x0, starting at v_start (m x N, clipped to the box; empty = zeros).
  // fixed_inputs (empty, or one flag per input): inputs held at zero over the whole horizon, e.g. an actuator
  // out of the problem. This is the same problem as the model without that column of F_u (the cost depends on
  // the inputs only through the states, plus mu |u|^2), and it keeps the prepared explicit form usable.
  // force0_N: with an actuator force lag (ModalOcp::has_actuator_lag()), the force acting before step 0
  // (m, N, each within +-u_max so that the forces stay in the box; empty = zero); ignored without a lag. A
  // fixed input's force decays from its force0_N entry, so give 0 there for "the same problem as without it".
  // previous_command_N: u_-1 of an input-rate term (ModalOcp, OcpSpec::input_rate_weight_J; m, N; empty =
  // zero; ignored without it).
  // load_N: the constant load of the prediction (ModalOcp, OcpSpec::load_prediction; n_dof, N; empty = none).
  OcpSolution solve(const Eigen::VectorXd& x0, const Eigen::MatrixXd& v_start = Eigen::MatrixXd(),
                    const std::vector<bool>& fixed_inputs = {},
                    const Eigen::VectorXd& force0_N = Eigen::VectorXd(),
                    const Eigen::VectorXd& previous_command_N = Eigen::VectorXd(),
                    const Eigen::VectorXd& load_N = Eigen::VectorXd()) const;

  const ModalOcp& ocp() const { return ocp_; }
  const OcpSolverOptions& options() const { return options_; }

 private:
  const ModalOcp& ocp_;
  OcpSolverOptions options_;
};

// Receding-horizon warm start: drop the first step, repeat the last one.
Eigen::MatrixXd shift_inputs(const Eigen::MatrixXd& v);

}  // namespace hil::mpc
