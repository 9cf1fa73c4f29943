// The integral turnpike of the pH (supplied-energy) OCP, paper Proposition 3.4: optimal states satisfy
//   int_0^T dist(x(t), ker RQ cap ker W)^2 dt <= c   independently of T,
// and for invertible W (here W = Q) int_0^T |x|^2 dt <= c. Checked on the synthetic Rayleigh-damped shear
// frame (two storeys: 4 DOFs, 4 actuators, storey stiffness softened to 4e6 N/m) with h = 0.02 s and T = 1, 2, 4, 8 s
// (up to 1600 variables, solved exactly by the explicit form and the active-set method), where the paper
// tower's T = 8 s (67 200 variables, GPCG) would be too slow for ctest.
//
// What could fail: the integral could grow with T (linearly, if the optimum kept the structure away from
// rest), or the state in the middle of a long horizon could be far from zero. The counter-check is W = 0,
// where the proposition only bounds the distance to ker RQ = {p = 0} (the momenta): there the optimum
// withdraws the energy quasi-statically (the longer the horizon, the slower and the less is dissipated), so
// int |q|^2 grows linearly with T while int |p|^2 stays bounded, showing that the invertible W is needed for
// the full-state statement and that the test can tell the two apart.
#include <gtest/gtest.h>

#include <vector>

#include "model/ph_model.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace hil::mpc {
namespace {

constexpr double kStep_s = 0.02;
const std::vector<double> kHorizons_s = {1.0, 2.0, 4.0, 8.0};

struct TurnpikeRun {
  double T_s = 0.0;
  double int_p2 = 0.0;        // h sum |p_{k+1/2}|^2, (kg m/s)^2 s
  double int_q2 = 0.0;        // h sum |q_{k+1/2}|^2, m^2 s
  double int_energy = 0.0;    // h sum H(x_{k+1/2}), J s
  double mid_energy_J = 0.0;  // H(x_{k+1/2}) of the step at T/2 (the midpoint state the cost sees)
  double mid_grid_energy_J = 0.0;  // H(x_k) at the grid point T/2
  bool converged = false;
};

// Solves the pH problem for one horizon and integrates the state along the optimal trajectory.
TurnpikeRun run(const hil::model::PhModel& model, const StateWeight& weight, double T_s) {
  TurnpikeRun r;
  r.T_s = T_s;
  const int N = static_cast<int>(std::lround(T_s / kStep_s));
  OcpSpec spec{kStep_s, N, weight, ControlCost::kSuppliedEnergy, 0.0};
  ModalOcp ocp(model, spec);
  OcpSolverOptions options;
  options.kkt_tol_rel = 1e-10;
  OcpSolver solver(ocp, options);
  const auto sol = solver.solve(model.x0);
  r.converged = sol.converged;
  const int n = model.n_dof();
  const auto disc = hil::model::discretise_midpoint(model, kStep_s);
  Eigen::VectorXd x = model.x0;
  for (int k = 0; k < N; ++k) {
    const Eigen::VectorXd x1 = disc.step(x, sol.u_N.col(k));
    const Eigen::VectorXd xm = 0.5 * (x + x1);
    r.int_p2 += kStep_s * xm.head(n).squaredNorm();
    r.int_q2 += kStep_s * xm.tail(n).squaredNorm();
    r.int_energy += kStep_s * hil::model::hamiltonian(model, xm);
    if (k == N / 2) {
      r.mid_energy_J = hil::model::hamiltonian(model, xm);
      r.mid_grid_energy_J = hil::model::hamiltonian(model, x);
    }
    x = x1;
  }
  return r;
}

// Two storeys, storey stiffness 4e6 N/m; lateral load 2e4 N at the top (1e4 N below) so that the
// actuators (1e5 N) could also hold the static deflection: the W = 0 case is then not limited by the bounds.
test::SyntheticFrame frame() { return test::make_shear_frame(2, 1e5, 2e4, 4e6); }

std::vector<TurnpikeRun> run_all(const hil::model::PhModel& model, const StateWeight& weight) {
  std::vector<TurnpikeRun> runs;
  for (double T : kHorizons_s) {
    runs.push_back(run(model, weight, T));
    const auto& r = runs.back();
    std::printf("T = %g s: int|p|^2 = %.6e, int|q|^2 = %.6e, int H = %.6e J s, H(x_mid(T/2)) = %.3e J, "
                "H(x(T/2)) = %.3e J, converged %d\n",
                r.T_s, r.int_p2, r.int_q2, r.int_energy, r.mid_energy_J, r.mid_grid_energy_J, r.converged ? 1 : 0);
  }
  return runs;
}

TEST(Turnpike, PhCostWithInvertibleWeightHasABoundedStateIntegral) {
  const auto f = frame();
  const double H0 = hil::model::hamiltonian(f.model, f.model.x0);
  const auto runs = run_all(f.model, StateWeight::hamiltonian());
  for (const auto& r : runs) ASSERT_TRUE(r.converged) << "T = " << r.T_s;
  const auto& first = runs.front();
  for (const auto& r : runs) {
    // Bounded: the integrals for T = 2, 4, 8 are within 5 % of T = 1's (linear growth would be a factor 8).
    EXPECT_LT(r.int_p2, 1.05 * first.int_p2) << "T = " << r.T_s;
    EXPECT_LT(r.int_q2, 1.05 * first.int_q2) << "T = " << r.T_s;
    EXPECT_LT(r.int_energy, 1.05 * first.int_energy) << "T = " << r.T_s;
    // ... and they cannot be smaller than the part accumulated before the turnpike is reached.
    EXPECT_GT(r.int_energy, 0.95 * first.int_energy) << "T = " << r.T_s;
  }
  // In the middle of the long horizons the state the cost sees (the midpoint state) is at the turnpike
  // x = 0, and the closer the longer the horizon. (The grid states x_k are not: the optimum keeps an
  // odd-even oscillation x_k ~ (-1)^k xi, xi in im B, whose midpoints vanish, see docs/mpc.md, "Turnpike".)
  for (size_t i = 1; i < runs.size(); ++i) {
    EXPECT_LT(runs[i].mid_energy_J, runs[i - 1].mid_energy_J) << "T = " << runs[i].T_s;
    if (runs[i].T_s >= 4.0) {
      EXPECT_LT(runs[i].mid_energy_J, 1e-5 * H0) << "T = " << runs[i].T_s;
    }
  }
}

TEST(Turnpike, WithoutStateWeightOnlyTheMomentaAreBounded) {
  const auto f = frame();
  const double H0 = hil::model::hamiltonian(f.model, f.model.x0);
  const auto runs = run_all(f.model, StateWeight::zero());
  for (const auto& r : runs) ASSERT_TRUE(r.converged) << "T = " << r.T_s;
  const auto& first = runs.front();
  const auto& last = runs.back();
  // dist(x, ker RQ cap ker W) = |p|: bounded (the proposition with W = 0).
  for (const auto& r : runs) EXPECT_LT(r.int_p2, 1.05 * first.int_p2) << "T = " << r.T_s;
  // The full state is not: int |q|^2 grows about linearly (factor 8 from T = 1 to 8 s; asserted > 4), and
  // half-way through the long horizon a sizeable part of the energy is still in the structure.
  EXPECT_GT(last.int_q2, 4.0 * first.int_q2);
  EXPECT_GT(last.mid_energy_J, 0.05 * H0);
}

}  // namespace
}  // namespace hil::mpc
