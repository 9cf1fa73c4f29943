// The paper's Theorem 3.6 (control on singular arcs of the pH OCP) checked on the computed solutions.
//
// The theorem, re-derived (docs/mpc.md, "Singular arcs"): with mu = Q x + lambda the costate of the least-squares
// form J = H(x_T) + int x^T P x, P = W + QRQ (mu' = -2 P x - A^T mu, mu(T) = Q x(T)), the switching
// function is s = B^T mu. On an arc where s_I = 0, differentiating twice along the dynamics gives
//   B_I^T P B_I u_I = B_I^T [ (A^T P - P A) x + 1/2 (A^T)^2 mu - P B_A u_A ],
// which in the paper's lambda is B_I^T (QRQ + W) B_I u_I = B_I^T v - B_I^T (QRQ + W) B_A u_A with
// v = 1/2 ((Q A^2 - 2 W A + 2 A^T W) x + (A^T)^2 lambda): the paper's proof up to the sign of its A^T W term;
// the theorem as printed (M = B_I^T QRQ B_I and (QA^2 - 2W) x) agrees with it only for W = 0.
//
// The discrete solution (implicit midpoint, inputs held per step) and the costate: the modal adjoint
// (ModalOcp::adjoint_trajectory) gives mu_k = dJ/dx_k at the grid points, the gradient with respect to u_k is
// h B^T psi_k with psi_k = (mu_k + mu_{k+1})/2 the midpoint costate, and psi obeys the midpoint rule of the
// costate equation. On a discrete arc B_I^T psi_k = 0; but the discrete first derivative
// sigma_k = B_I^T (-2 P x_{k+1/2} - A^T psi_k) is only constrained in pairs (sigma_k + sigma_{k+1} = 0), so
// it is an alternating constant, and the inputs carry an odd-even (period 2h) oscillation that the formula
// does not see: the raw u_k miss the formula by tens of per cent of u_max (what the documentation recorded before).
// Differencing twice exactly, the [1 2 1]/4-filtered inputs satisfy the theorem's formula at the equally
// filtered midpoint state and costate exactly (a discrete identity, to the solver's accuracy), and the
// [1 3 3 1]/8-filtered inputs at a grid point agree with the formula at (x_k, mu_k) to O(h^2).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "model/ph_model.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace hil::mpc {
namespace {

using hil::model::PhModel;

// Two masses (1 and 1.5 kg) on springs (3 and 1 N/m coupling), one actuator on the first, Rayleigh damping:
// 4 states, frequencies 0.6 and 1.9 rad/s, so that the OCP can be solved exactly for small h.
PhModel two_mass(double u_max_N, double q1_m, double q2_m) {
  Eigen::MatrixXd M(2, 2), K(2, 2), Fu(2, 1);
  M << 1.0, 0.0, 0.0, 1.5;
  K << 3.0, -1.0, -1.0, 1.0;
  Fu << 1.0, 0.0;
  const Eigen::MatrixXd D = 0.05 * M + 0.05 * K;
  PhModel m = hil::model::make_ph_model(M, D, K, Fu);
  m.name = "two masses";
  m.u_max = Eigen::VectorXd::Constant(1, u_max_N);
  m.x0 = Eigen::VectorXd::Zero(4);
  m.x0.tail(2) << q1_m, q2_m;
  return m;
}

// Worst deviations on the singular arcs' interiors, in units of u_max.
struct ArcCheck {
  int points = 0;             // steps checked
  double switching = 0.0;     // max |B_I^T psi_k| (the switching function on the arcs)
  double raw = 0.0;           // u_k against the formula at (x_{k+1/2}, psi_k)
  double filtered = 0.0;      // [1 2 1]/4 inputs against the formula at the filtered midpoint values
  double grid = 0.0;          // [1 3 3 1]/8 inputs against the formula at the grid point (x_k, mu_k)
  double printed = 0.0;       // the theorem as printed, filtered as in `filtered`
  double alternating = 0.0;   // max |sigma_k|, the alternating discrete derivative of the switching function
};

constexpr double kFreeTol = 1e-9;  // |v| < 1 - kFreeTol: the input is off its bound

ArcCheck check_arcs(const PhModel& model, const StateWeight& weight, double T_s, int N, double margin_s,
                    const OcpSolverOptions& options) {
  OcpSpec spec{T_s / N, N, weight, ControlCost::kSuppliedEnergy, 0.0};
  ModalOcp ocp(model, spec);
  OcpSolver solver(ocp, options);
  const auto sol = solver.solve(model.x0);
  EXPECT_TRUE(sol.converged) << sol.status << " (N = " << N << ")";
  const double h = spec.h_s;
  const int n = model.n_state(), m = model.n_inputs();
  const double u_max = model.u_max.maxCoeff();
  const auto disc = hil::model::discretise_midpoint(model, h);
  Eigen::MatrixXd X(n, N + 1);
  X.col(0) = model.x0;
  for (int k = 0; k < N; ++k) X.col(k + 1) = disc.step(X.col(k), sol.u_N.col(k));
  // mu = Q x + lambda (the paper's lambda from the discrete adjoint).
  const Eigen::MatrixXd Mu = ocp.adjoint_trajectory(model.x0, sol.v) + model.Q * X;
  const Eigen::MatrixXd A = model.A(), &B = model.B, &Q = model.Q, &R = model.R, W = ocp.physical_weight();
  const Eigen::MatrixXd QRQ = Q * R * Q, P = W + QRQ;
  const Eigen::MatrixXd Gx = A.transpose() * P - P * A, Gmu = 0.5 * A.transpose() * A.transpose();
  const Eigen::MatrixXd Gx_printed = 0.5 * (Q * A * A - 2.0 * W), Glam = 0.5 * A.transpose() * A.transpose();
  Eigen::MatrixXd Xm(n, N), Psi(n, N);
  for (int k = 0; k < N; ++k) {
    Xm.col(k) = 0.5 * (X.col(k) + X.col(k + 1));
    Psi.col(k) = 0.5 * (Mu.col(k) + Mu.col(k + 1));
  }
  auto is_free = [&](int i, int k) { return std::abs(sol.v(i, k)) < 1.0 - kFreeTol; };
  ArcCheck c;
  const int margin = std::max(2, static_cast<int>(std::ceil(margin_s / h)));
  for (int k = margin; k + margin < N; ++k) {
    std::vector<int> I, Ai;
    for (int i = 0; i < m; ++i) (is_free(i, k) ? I : Ai).push_back(i);
    if (I.empty()) continue;
    // The arc's interior: the same inputs free (and the others at the same bound) within the margin.
    bool interior = true;
    for (int j = k - margin; j <= k + margin && interior; ++j)
      for (int i = 0; i < m; ++i)
        if (is_free(i, j) != is_free(i, k) || (!is_free(i, j) && sol.v(i, j) != sol.v(i, k))) interior = false;
    if (!interior) continue;
    const int nI = static_cast<int>(I.size()), nA = static_cast<int>(Ai.size());
    Eigen::MatrixXd BI(n, nI), BA(n, nA);
    Eigen::VectorXd uA(nA);
    for (int j = 0; j < nI; ++j) BI.col(j) = B.col(I[j]);
    for (int j = 0; j < nA; ++j) {
      BA.col(j) = B.col(Ai[j]);
      uA[j] = sol.u_N(Ai[j], k);
    }
    const auto corrected = (BI.transpose() * P * BI).ldlt();
    const auto as_printed = (BI.transpose() * QRQ * BI).ldlt();
    // The formula at a state and costate (corrected) or state and lambda (as printed).
    auto formula = [&](const Eigen::VectorXd& x, const Eigen::VectorXd& mu) -> Eigen::VectorXd {
      return corrected.solve(BI.transpose() * (Gx * x + Gmu * mu - P * BA * uA));
    };
    auto formula_printed = [&](const Eigen::VectorXd& x, const Eigen::VectorXd& mu) -> Eigen::VectorXd {
      return as_printed.solve(BI.transpose() * (Gx_printed * x + Glam * (mu - Q * x) - QRQ * BA * uA));
    };
    auto uI = [&](int kk) {
      Eigen::VectorXd u(nI);
      for (int j = 0; j < nI; ++j) u[j] = sol.u_N(I[j], kk);
      return u;
    };
    const Eigen::VectorXd xf = 0.25 * (Xm.col(k - 1) + 2.0 * Xm.col(k) + Xm.col(k + 1));
    const Eigen::VectorXd pf = 0.25 * (Psi.col(k - 1) + 2.0 * Psi.col(k) + Psi.col(k + 1));
    const Eigen::VectorXd uf = 0.25 * (uI(k - 1) + 2.0 * uI(k) + uI(k + 1));
    const Eigen::VectorXd ug = (uI(k - 2) + 3.0 * uI(k - 1) + 3.0 * uI(k) + uI(k + 1)) / 8.0;
    ++c.points;
    c.switching = std::max(c.switching, (BI.transpose() * Psi.col(k)).cwiseAbs().maxCoeff());
    c.alternating = std::max(c.alternating,
                             (BI.transpose() * (-2.0 * P * Xm.col(k) - A.transpose() * Psi.col(k))).cwiseAbs().maxCoeff());
    c.raw = std::max(c.raw, (uI(k) - formula(Xm.col(k), Psi.col(k))).cwiseAbs().maxCoeff() / u_max);
    c.filtered = std::max(c.filtered, (uf - formula(xf, pf)).cwiseAbs().maxCoeff() / u_max);
    c.grid = std::max(c.grid, (ug - formula(X.col(k), Mu.col(k))).cwiseAbs().maxCoeff() / u_max);
    c.printed = std::max(c.printed, (uf - formula_printed(xf, pf)).cwiseAbs().maxCoeff() / u_max);
  }
  std::printf("%s, N = %d, h = %.4g s: %d arc steps, switching %.2e, alternating sigma %.2e; |u - formula| / u_max: "
              "raw %.3e, [1 2 1] filtered %.3e, grid point %.3e, as printed %.3e\n",
              model.name.c_str(), N, h, c.points, c.switching, c.alternating, c.raw, c.filtered, c.grid, c.printed);
  return c;
}

OcpSolverOptions exact_options() {
  OcpSolverOptions o;
  o.kkt_tol_rel = 1e-12;
  o.max_iterations = 3000;
  return o;
}

const std::vector<int> kSteps = {100, 200, 400};

// The checks every weight shares; returns the check per N (kSteps).
std::vector<ArcCheck> check_convergence(const PhModel& model, const StateWeight& weight, int min_points_at_100) {
  std::vector<ArcCheck> checks;
  for (int N : kSteps) {
    const ArcCheck c = check_arcs(model, weight, 4.0, N, 0.1, exact_options());
    EXPECT_GE(c.points, min_points_at_100 * N / 100) << "N = " << N;
    // The discrete adjoint is the costate: the switching function vanishes on the arcs.
    EXPECT_LT(c.switching, 1e-8) << "N = " << N;
    // The exact discrete identity, to the solver's accuracy (its KKT tolerance amplified by about 1/h^3):
    // well below the discretisation error of the grid-point comparison.
    EXPECT_LT(c.filtered, 1e-5) << "N = " << N;
    EXPECT_LT(c.filtered, 0.2 * c.grid) << "N = " << N;
    // The raw inputs carry the odd-even oscillation: far from the formula, much farther than the filtered ones.
    EXPECT_GT(c.raw, 1e-2) << "N = " << N;
    EXPECT_GT(c.raw, 100.0 * c.grid) << "N = " << N;
    checks.push_back(c);
  }
  // Second order: each halving of h divides the grid-point error by about 4.
  for (size_t i = 1; i < checks.size(); ++i) {
    EXPECT_GT(checks[i - 1].grid / checks[i].grid, 3.5) << "N = " << kSteps[i];
    EXPECT_LT(checks[i - 1].grid / checks[i].grid, 4.5) << "N = " << kSteps[i];
  }
  EXPECT_LT(checks.back().grid, 5e-5);
  return checks;
}

TEST(SingularArc, WithoutStateWeightTheFormulaHoldsToSecondOrder) {
  // W = 0, an actuator strong enough to hold the static deflection: the optimum drains the energy along a
  // singular arc that covers most of the horizon. The printed theorem and the corrected one coincide here.
  const PhModel model = two_mass(3.0, 1.0, 1.0);
  for (const auto& c : check_convergence(model, StateWeight::zero(), 80)) EXPECT_LE(c.printed, 1.0001 * c.filtered + 1e-12);
}

TEST(SingularArc, WithStateWeightOnlyTheCorrectedFormulaHolds) {
  // W = Q: bang arcs with singular arcs between them; the printed theorem misses by several u_max.
  const PhModel model = two_mass(1.0, 1.0, 2.0);
  for (const auto& c : check_convergence(model, StateWeight::hamiltonian(), 15)) EXPECT_GT(c.printed, 1.0);
}

TEST(SingularArc, DiscreteIdentityOnTheSyntheticFrame) {
  // 6 storeys, 12 actuators, several inputs free at a time (B_A u_A present): the exact discrete identity
  // for the paper's two kinds of weight; the raw inputs miss the formula by more than half of u_max.
  const auto f = test::make_shear_frame();
  OcpSolverOptions o;
  o.kkt_tol_rel = 1e-10;
  for (const auto& w : {StateWeight::hamiltonian(), StateWeight::dof_subset(f.top_dofs)}) {
    const ArcCheck c = check_arcs(f.model, w, 0.5, 100, 0.02, o);
    EXPECT_GT(c.points, 10);
    EXPECT_LT(c.switching, 1e-8);
    EXPECT_LT(c.filtered, 1e-5);
    EXPECT_GT(c.raw, 0.1);
  }
}

}  // namespace
}  // namespace hil::mpc
