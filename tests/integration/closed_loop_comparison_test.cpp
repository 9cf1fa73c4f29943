// The paper's comparison in closed loop (issue: mpc in closed loop over DDS): the paper's tower from its
// wind deflection over 1 s, ideal actuators, lockstep, three processes (plant_sim, the MHE estimator, mpc on
// the estimate), the MPC (horizon 0.5 s at 100 Hz) with the pH cost
// and with the quadratic cost (mu = 1e-6, 1e-8), each run through hil-launch with real processes. The
// energy withdrawn in closed loop is compared with the open-loop optimum of the same problem (T = 1 s,
// 300 midpoint steps, the OCP library) and with the uncontrolled case (nothing withdrawn).
#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "deploy/recorder/record_table.hpp"
#include "model/building.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "mpc/paper_study.hpp"
#include "tests/support/child_process.hpp"

namespace {
using namespace std::chrono_literals;
namespace fs = std::filesystem;

struct ClosedLoop {
  double withdrawn_J = 0, dissipated_J = 0, remaining_J = 0, initial_J = 0;
};

ClosedLoop run_closed_loop(const std::string& tag, const std::vector<std::string>& sets) {
  const fs::path out = fs::temp_directory_path() / ("hil_cl_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(out);
  std::vector<std::string> argv = {hil::test::bin_dir() + "/hil-launch",
                                   hil::test::source_dir() + "/deploy/scenarios/ideal-estimator.toml", "--out", out.string()};
  for (const auto& s : sets) { argv.push_back("--set"); argv.push_back(s); }
  hil::test::ChildProcess run(argv);
  EXPECT_EQ(run.wait(600s), 0) << run.output();
  size_t rows = 0, cols = 0;
  const std::string mat = (out / "record.mat").string();
  auto H = hil::record::read_mat_field(mat, "plant_truth", "hamiltonian_J", &rows, &cols);
  auto sup = hil::record::read_mat_field(mat, "plant_truth", "supplied_J", &rows, &cols);
  auto dis = hil::record::read_mat_field(mat, "plant_truth", "dissipated_J", &rows, &cols);
  ClosedLoop r{-sup.back(), dis.back(), H.back(), H.front()};
  fs::remove_all(out);
  return r;
}

TEST(ClosedLoopComparison, EnergyOptimalMpcWithdrawsMostAndNearTheOpenLoopOptimum) {
  const auto model = hil::model::load_model(hil::test::source_dir() + "/deploy/buildings/paper-6storey.toml");
  // Open-loop optimum of the pH cost with W = Q (the paper's Table 1 problem).
  hil::mpc::OcpSpec spec;
  spec.h_s = 1.0 / 300.0;
  spec.n_steps = 300;
  spec.weight = hil::mpc::StateWeight::hamiltonian();
  spec.cost = hil::mpc::ControlCost::kSuppliedEnergy;
  hil::mpc::ModalOcp ocp(model, spec);
  const auto sol = hil::mpc::OcpSolver(ocp).solve(model.x0);
  ASSERT_TRUE(sol.converged) << sol.status;
  const auto open_loop = hil::mpc::account_energy(model, spec.h_s, model.x0, sol.u_N);

  const ClosedLoop ph = run_closed_loop("ph", {"cost=ph"});
  const ClosedLoop lq6 = run_closed_loop("lq6", {"cost=lq", "mu=1e-6"});
  const ClosedLoop lq8 = run_closed_loop("lq8", {"cost=lq", "mu=1e-8"});
  std::printf("| case | withdrawn | dissipated | remaining | initial |\n|---|---|---|---|---|\n");
  std::printf("| uncontrolled (open loop) | 0 J | - | - | %.1f J |\n", open_loop.initial_J);
  std::printf("| open-loop optimum, pH cost | %.1f J | %.1f J | %.3g J | %.1f J |\n", open_loop.withdrawn_J,
              open_loop.dissipated_J, open_loop.remaining_J, open_loop.initial_J);
  for (auto [name, r] : std::map<std::string, ClosedLoop>{{"closed loop, pH cost", ph},
                                                          {"closed loop, quadratic mu=1e-6", lq6},
                                                          {"closed loop, quadratic mu=1e-8", lq8}})
    std::printf("| %s | %.1f J | %.1f J | %.3g J | %.1f J |\n", name.c_str(), r.withdrawn_J, r.dissipated_J,
                r.remaining_J, r.initial_J);

  EXPECT_NEAR(ph.initial_J, open_loop.initial_J, 1e-6 * open_loop.initial_J);
  EXPECT_GE(ph.withdrawn_J, 0.8 * open_loop.withdrawn_J);
  EXPECT_GT(ph.withdrawn_J, lq6.withdrawn_J);
  EXPECT_GT(ph.withdrawn_J, lq8.withdrawn_J);
  EXPECT_GT(lq6.withdrawn_J, 0.0);  // the uncontrolled case withdraws nothing: control does something
}

}  // namespace
