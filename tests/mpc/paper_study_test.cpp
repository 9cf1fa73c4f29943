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
