// The fast solver against Ipopt on the same discrete problem (Ipopt solves the sparse form with states in
// physical coordinates, no modal transformation): objectives within 1e-6 relative, inputs within 1 % of
// u_max in the max norm. On the synthetic frame for every cost and weight, and on the paper's tower on a
// shorter horizon (T = 1/30 s, N = 10 steps of the paper's h = 1/300 s) for both of the paper's weights.
#include <gtest/gtest.h>

#include <filesystem>

#include "model/building.hpp"
#include "mpc/ipopt_reference.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "mpc/paper_study.hpp"
#include "tests/mpc/synthetic_models.hpp"

namespace hil::mpc {
namespace {

constexpr double kObjectiveRelTol = 1e-6;
constexpr double kInputTolFractionOfUmax = 0.01;

void expect_match(const hil::model::PhModel& model, const OcpSpec& spec, const std::string& what) {
  ModalOcp ocp(model, spec);
  OcpSolver solver(ocp);
  const auto fast = solver.solve(model.x0);
  ASSERT_TRUE(fast.converged) << what << ": " << fast.status;
  const auto ip = solve_with_ipopt(model, spec, model.x0);
  ASSERT_TRUE(ip.success) << what << ": " << ip.status;
  const double scale = std::max(std::abs(ip.objective), hil::model::hamiltonian(model, model.x0));
  EXPECT_LE(std::abs(fast.objective - ip.objective), kObjectiveRelTol * scale)
      << what << ": fast " << fast.objective << " vs Ipopt " << ip.objective;
  // Ipopt's reported objective is its own evaluation; the fast solver's objective at Ipopt's inputs agrees.
  EXPECT_NEAR(ocp.objective(model.x0, ip.v), ip.objective, 1e-8 * scale) << what;
  EXPECT_LE((fast.v - ip.v).cwiseAbs().maxCoeff(), kInputTolFractionOfUmax) << what;
}

TEST(IpoptReference, MatchesTheFastSolverOnASyntheticFrame) {
  const auto f = test::make_shear_frame();
  for (auto cost : {ControlCost::kSuppliedEnergy, ControlCost::kQuadratic})
    for (const auto& w : {StateWeight::hamiltonian(), StateWeight::dof_subset(f.top_dofs)})
      for (double mu : {1e-6, 1e-8}) {
        if (cost == ControlCost::kSuppliedEnergy && mu != 1e-6) continue;
        OcpSpec spec{0.01, 60, w, cost, mu};
        expect_match(f.model, spec,
                     std::string(cost == ControlCost::kSuppliedEnergy ? "pH" : "LQ mu=" + std::to_string(mu)) +
                         (w.kind == StateWeight::Kind::kHamiltonian ? " W=Q" : " top"));
      }
}

TEST(IpoptReference, MatchesTheFastSolverForAStateBlockWeight) {
  // p^T Wp p + q^T Wq q (StateWeight::state_blocks): the S-rows and columns of Q, S = the top storey.
  const auto f = test::make_shear_frame();
  const test::StateBlocks b = test::top_storey_blocks(f);
  const StateWeight w = StateWeight::state_blocks(b.Wp, b.Wq);
  expect_match(f.model, OcpSpec{0.01, 60, w, ControlCost::kSuppliedEnergy, 0.0}, "pH state blocks");
  expect_match(f.model, OcpSpec{0.01, 60, w, ControlCost::kQuadratic, 1e-8}, "LQ mu=1e-8 state blocks");
}

TEST(IpoptReference, MatchesTheFastSolverOnThePaperTowerShortHorizon) {
  const std::string path = std::string(std::getenv("HIL_SOURCE_DIR") ? std::getenv("HIL_SOURCE_DIR") : ".") +
                           "/deploy/buildings/paper-6storey.toml";
  const auto model = hil::model::load_model(path);
  // Ipopt (MUMPS) needs about 0.5 s per iteration for N = 10 on the full tower, so the horizon is short.
  for (auto weight : {PaperWeight::kHamiltonian, PaperWeight::kTopStorey}) {
    OcpSpec spec{1.0 / 300.0, 10, paper_state_weight(model, weight), ControlCost::kSuppliedEnergy, 0.0};
    expect_match(model, spec, weight == PaperWeight::kHamiltonian ? "paper pH W=Q" : "paper pH top");
  }
  OcpSpec lq{1.0 / 300.0, 10, paper_state_weight(model, PaperWeight::kTopStorey), ControlCost::kQuadratic, 1e-8};
  expect_match(model, lq, "paper LQ 1e-8 top");
}

}  // namespace
}  // namespace hil::mpc
