#pragma once
// The paper's numerical study (section "Active vibration damping of the high-rise building"): for one state
// weight (W = Q, or the Hamiltonian of the upmost storey), the uncontrolled response and the optimal
// open-loop responses of the quadratic cost (mu = 1e-6, 1e-8) and of the supplied-energy (pH) cost, on
// T = 1 s with N = 300 midpoint steps, from the building's wind-deflected initial state. Each case is
// simulated in physical coordinates with the exact midpoint energy account (model/ph_model.hpp), so that
// initial = withdrawn + dissipated + remaining closes to round-off.
//
// Used by hil-ocp (tables, CSV, plots, report) and by the tests that assert the paper's findings.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/building.hpp"
#include "model/ph_model.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"

namespace hil::mpc {

// The energy account and time series of one input sequence u (m x N) from x0 on the midpoint grid.
struct EnergyAccount {
  double initial_J = 0.0;       // H(x_0)
  double withdrawn_J = 0.0;     // -h sum u_k^T y_{k+1/2}
  double dissipated_J = 0.0;    // h sum |R^1/2 Q x_{k+1/2}|^2
  double remaining_J = 0.0;     // H(x_N)
  double balance_residual_J = 0.0;  // initial - withdrawn - dissipated - remaining
  double state_cost = 0.0;      // h sum x_{k+1/2}^T W x_{k+1/2} (for the W given)
  double integral_x2 = 0.0;     // h sum |x_{k+1/2}|^2 (turnpike), in the state's SI units
  Eigen::VectorXd t_s;          // N+1 grid times
  Eigen::VectorXd hamiltonian_J;       // H(x_k)
  Eigen::VectorXd withdrawn_cum_J;     // cumulative withdrawn energy up to t_k
  Eigen::VectorXd top_displacement_m;  // mean ux of the top level's nodes at t_k (empty if no labels)
};

EnergyAccount account_energy(const hil::model::PhModel& model, double h_s, const Eigen::VectorXd& x0,
                             const Eigen::MatrixXd& u_N, const Eigen::MatrixXd& W = Eigen::MatrixXd());

struct StudyCase {
  std::string key;    // uncontrolled, lq_mu_1e-6, lq_mu_1e-8, ph
  std::string label;  // for tables
  EnergyAccount energy;
  Eigen::MatrixXd u_N;       // m x N
  double objective = 0.0;    // J of the case's OCP (0 for uncontrolled)
  double solve_s = 0.0;      // wall
  double solve_cpu_s = 0.0;  // CPU of the solving thread
  int iterations = 0;
  int hessian_products = 0;
  int active_bounds = 0;
  double kkt_residual = 0.0;
  bool converged = true;
};

enum class PaperWeight { kHamiltonian, kTopStorey };

struct PaperStudy {
  std::string weight_key;  // "hamiltonian" or "top-storey"
  std::string weight_label;
  double h_s = 0.0;
  int n_steps = 0;
  std::vector<StudyCase> cases;
};

struct PaperStudyOptions {
  double horizon_s = 1.0;
  int n_steps = 300;  // 301 grid points
  std::vector<double> mus = {1e-6, 1e-8};
  OcpSolverOptions solver;
  // Which reading of "the Hamiltonian of the upmost storey" (top_storey_weight), and a factor on it.
  std::string top_storey_variant = "dof-energy";
  double top_storey_scale = 1.0;
  // When set, the top-storey weight used instead of top_storey_weight(variant, scale) (e.g. the
  // "elements" reading, which needs the building).
  std::optional<StateWeight> top_storey_weight;
};

// The state weight of the paper's choice for this model (the top storey: model/building.hpp
// dofs_at_top_level, the "dof-energy" variant below).
StateWeight paper_state_weight(const hil::model::PhModel& model, PaperWeight weight);

// Readings of the paper's top-storey weight (it is not written out there), S = the DOFs of the highest
// level's nodes, E their selection, x = (p, q), qdot = M^-1 p; every one times `scale`:
//   "dof-energy"    qdot_S^T M_SS qdot_S + q_S^T K_SS q_S  (twice the kinetic + potential energy of the top
//                   level's own DOFs; the default)
//   "state-block"   p_S^T (M^-1)_SS p_S + q_S^T K_SS q_S   (W = the S-rows and columns of Q in x)
//   "translations"  "dof-energy" on the translational DOFs of S only
//   "displacement"  q_S^T K_SS q_S (the potential part only: the paper's section title "displacements")
//   "elements"      twice the kinetic + potential energy of the top storey's elements (top_storey_element_weight;
//                   needs the building, so top_storey_weight throws for it)
// Throws std::invalid_argument for another name or a model without node labels.
StateWeight top_storey_weight(const hil::model::PhModel& model, const std::string& variant, double scale = 1.0);
inline const std::vector<std::string>& top_storey_variants() {
  static const std::vector<std::string> v = {"dof-energy", "state-block", "translations", "displacement", "elements"};
  return v;
}
// The "elements" reading: the elements with both nodes between the two highest levels (on the paper tower
// the 4 columns of storey 6 and the floor and plan bars of level 6; not the facade diagonals, which span
// three storeys): x^T W x = qdot^T M_top qdot + q^T K_top q with M_top, K_top their assembled element
// matrices (the same element matrices and DOF map as the model), times scale. `model` must be
// assemble_model(building).
StateWeight top_storey_element_weight(const hil::model::Building& building, const hil::model::PhModel& model,
                                      double scale = 1.0);

PaperStudy run_paper_study(const hil::model::PhModel& model, PaperWeight weight, const PaperStudyOptions& options = {});

// The paper's table rows (from its Tables 1 and 2, docs/paper-6storey.md, "The paper's tables"), same case keys.
struct PaperRow {
  const char* key;
  double withdrawn_J, dissipated_J, remaining_J, initial_J;
};
std::vector<PaperRow> paper_reference_rows(PaperWeight weight);

// Markdown table of the study beside the paper's figures with relative deviations.
std::string study_markdown(const PaperStudy& study, PaperWeight weight);
// CSV of the same (one row per case).
std::string study_csv(const PaperStudy& study, PaperWeight weight);

// The integral turnpike (paper, Proposition 3.4 with W = Q invertible): for the pH problem the optimal
// states satisfy int_0^T |x|^2 dt <= c independently of T. One row per horizon, same step h.
struct TurnpikeRow {
  double horizon_s = 0.0;
  int n_steps = 0;
  double integral_x2 = 0.0;  // h sum |x_{k+1/2}|^2 (SI units of x = (p, q) mixed, as in the proposition)
  double integral_w = 0.0;   // h sum x^T W x = int 2 H dt, J s
  double withdrawn_J = 0.0;
  double solve_s = 0.0;
  int iterations = 0;
  bool converged = false;
  Eigen::VectorXd t_s, x2;   // |x(t_k)|^2 on the grid, for the plot
};
std::vector<TurnpikeRow> run_turnpike_study(const hil::model::PhModel& model, const std::vector<double>& horizons_s,
                                            double h_s = 1.0 / 300.0, const OcpSolverOptions& options = {});
std::string turnpike_markdown(const std::vector<TurnpikeRow>& rows);

}  // namespace hil::mpc
