// The paper's qualitative findings on the paper's tower (T = 1 s, 301 grid points), from the same code
// that hil-ocp paper runs: the pH cost withdraws more energy than both quadratic costs for W = Q and for the
// top-storey weight; for the top-storey weight the quadratic cost withdraws less at mu = 1e-8 than at
// mu = 1e-6; every row closes the discrete energy balance to 1e-6 of the initial energy.
#include <gtest/gtest.h>

#include <cstdlib>
#include <map>

#include "model/building.hpp"
#include "mpc/paper_study.hpp"

namespace hil::mpc {
namespace {

hil::model::PhModel paper_model() {
  const char* src = std::getenv("HIL_SOURCE_DIR");
  return hil::model::load_model(std::string(src ? src : ".") + "/deploy/buildings/paper-6storey.toml");
}

std::map<std::string, StudyCase> by_key(const PaperStudy& s) {
  std::map<std::string, StudyCase> m;
  for (const auto& c : s.cases) m[c.key] = c;
  return m;
}

void check_common(const PaperStudy& study) {
  ASSERT_EQ(study.cases.size(), 4u);
  for (const auto& c : study.cases) {
    EXPECT_TRUE(c.converged) << study.weight_key << "/" << c.key;
    EXPECT_LE(std::abs(c.energy.balance_residual_J), 1e-6 * c.energy.initial_J) << study.weight_key << "/" << c.key;
    EXPECT_GE(c.energy.dissipated_J, 0.0);
    EXPECT_GE(c.energy.remaining_J, 0.0);
  }
  auto m = by_key(study);
  EXPECT_EQ(m["uncontrolled"].energy.withdrawn_J, 0.0);
  EXPECT_GT(m["ph"].energy.withdrawn_J, m["lq_mu_1e-6"].energy.withdrawn_J) << study.weight_key;
  EXPECT_GT(m["ph"].energy.withdrawn_J, m["lq_mu_1e-8"].energy.withdrawn_J) << study.weight_key;
  // Control damps: less energy remains than without control.
  for (const char* k : {"lq_mu_1e-6", "lq_mu_1e-8", "ph"})
    EXPECT_LT(m[k].energy.remaining_J, m["uncontrolled"].energy.remaining_J) << study.weight_key << "/" << k;
}

// The readings of the top-storey weight (docs/mpc.md, "The top-storey weight: readings tried") are what they say.
TEST(PaperStudy, TopStoreyWeightReadings) {
  const char* src = std::getenv("HIL_SOURCE_DIR");
  const auto building = hil::model::parse_building_file(std::string(src ? src : ".") + "/deploy/buildings/paper-6storey.toml");
  const auto model = hil::model::assemble_model(building);
  const int n = model.n_dof();
  const auto top = hil::model::dofs_at_top_level(model);
  ASSERT_EQ(top.size(), 24u);
  // A rigid translation of the whole tower in x (every ux DOF = 1 m), as q: no strain in any element.
  Eigen::VectorXd q = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i)
    if (model.dofs[static_cast<size_t>(i)].component == 0) q[i] = 1.0;
  const StateWeight el = top_storey_element_weight(building, model);
  ASSERT_EQ(el.kind, StateWeight::Kind::kStateBlocks);
  EXPECT_LT(std::abs(q.dot(el.Wq * q)), 1e-6 * el.Wq.norm());
  // ... but the DOF reading (top DOFs moved, all others held) stores q_S^T K_SS q_S > 0.
  const StateWeight de = top_storey_weight(model, "dof-energy", 2.0);
  EXPECT_GT(q.dot(de.Wq * q), 1e3);
  // Kinetic parts at a rigid x velocity v = 1 m/s (p = M v): the elements' mass times v^2 (4 columns and
  // 8 bars of the top storey: 2 * 1/2 m v^2 = m), against the top nodes' own mass M_SS.
  const Eigen::VectorXd p = model.M * q;
  const double m_el = p.dot(el.Wp * p);
  EXPECT_GT(m_el, 0.0);
  EXPECT_LT(m_el, model.mass_kg);
  // The translational reading drops the rotations: its K part is the ux/uy/uz block only.
  const StateWeight tr = top_storey_weight(model, "translations");
  for (int d : top)
    if (model.dofs[static_cast<size_t>(d)].component >= 3) {
      EXPECT_EQ(tr.Wq.row(d).norm(), 0.0);
    }
  EXPECT_THROW(top_storey_weight(model, "elements"), std::invalid_argument);
  EXPECT_THROW(top_storey_weight(model, "nonsense"), std::invalid_argument);
}

TEST(PaperStudy, HamiltonianWeightPhWithdrawsMostEnergy) {
  const auto model = paper_model();
  const auto study = run_paper_study(model, PaperWeight::kHamiltonian);
  check_common(study);
  auto m = by_key(study);
  // W = Q: monotone in mu (paper, Fig. 2 / Table 1).
  EXPECT_GT(m["lq_mu_1e-8"].energy.withdrawn_J, m["lq_mu_1e-6"].energy.withdrawn_J);
  // Close to the paper's initial energy 13906 J (the model file gives 13909 J).
  EXPECT_NEAR(m["ph"].energy.initial_J, 13906.0, 0.01 * 13906.0);
}

TEST(PaperStudy, TopStoreyWeightPhWithdrawsMostAndQuadraticIsNotMonotone) {
  const auto model = paper_model();
  const auto study = run_paper_study(model, PaperWeight::kTopStorey);
  check_common(study);
  auto m = by_key(study);
  EXPECT_LT(m["lq_mu_1e-8"].energy.withdrawn_J, m["lq_mu_1e-6"].energy.withdrawn_J);
}

}  // namespace
}  // namespace hil::mpc
