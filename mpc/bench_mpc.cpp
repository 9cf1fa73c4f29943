// bench_mpc: the MPC step (warm-started receding-horizon solve) on the full paper model, in closed loop
// with the midpoint-discretised plant in the same process (no DDS: the solver's time only).
// Prints a table, then one JSON line: median_ms, p99_ms, horizon_steps, n_inputs, n_state, and the same
// median iterations and the energy left at the end.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "model/building.hpp"
#include "mpc/mpc_controller.hpp"

namespace {
double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_mpc: MPC step time on the full paper model"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  double rate_hz = 100, horizon_s = 0.5, duration_s = 1.0, budget_ms = 1000;
  std::string cost = "ph";
  app.add_option("--building", building)->check(CLI::ExistingFile);
  app.add_option("--control-rate-hz", rate_hz);
  app.add_option("--horizon-s", horizon_s);
  app.add_option("--duration-s", duration_s, "simulated closed loop per repetition");
  app.add_option("--cost", cost)->check(CLI::IsMember({"ph", "lq"}));
  app.add_option("--solve-budget-ms", budget_ms);
  double kkt_tol = hil::mpc::MpcConfig{}.solver.kkt_tol_rel;
  app.add_option("--kkt-tol", kkt_tol, "relative KKT tolerance of the solver");
  CLI11_PARSE(app, argc, argv);

  const auto model = hil::model::load_model(building);
  hil::mpc::MpcConfig cfg;
  cfg.control_period_s = 1.0 / rate_hz;
  cfg.horizon_steps = static_cast<int>(std::lround(horizon_s * rate_hz));
  cfg.cost = cost == "ph" ? hil::mpc::ControlCost::kSuppliedEnergy : hil::mpc::ControlCost::kQuadratic;
  cfg.mu = 1e-6;
  cfg.solve_budget_s = budget_ms * 1e-3;
  cfg.solver.kkt_tol_rel = kkt_tol;
  const auto plant = hil::model::discretise_midpoint(model, cfg.control_period_s);
  const int steps = static_cast<int>(std::lround(duration_s * rate_hz));

  auto run = [&](bool /*warm*/, std::vector<double>& ms, std::vector<double>& iters) {
    hil::mpc::MpcController mpc(model, cfg);
    Eigen::VectorXd x = model.x0;
    for (int k = 0; k < steps; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto step = mpc.step(x);
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      iters.push_back(step.solution.iterations);
      x = plant.step(x, step.force_N);
    }
    return hil::model::hamiltonian(model, x);
  };
  std::vector<double> warm_ms, warm_it;
  const double h_end = run(true, warm_ms, warm_it);
  std::printf("MPC step, full model: n_state %d, %d inputs, horizon %d steps of %.1f ms, %d periods\n",
              model.n_state(), model.n_inputs(), cfg.horizon_steps, cfg.control_period_s * 1e3, steps);
  std::printf("  warm-started: median %.3f ms, p99 %.3f ms, median iterations %.0f; H(end) = %.3g J\n",
              quantile(warm_ms, 0.5), quantile(warm_ms, 0.99), quantile(warm_it, 0.5), h_end);
  std::printf("{\"median_ms\":%.6g,\"p99_ms\":%.6g,\"horizon_steps\":%d,\"n_inputs\":%d,\"n_state\":%d,"
              "\"median_iterations\":%.6g,\"final_energy_J\":%.6g}\n",
              quantile(warm_ms, 0.5), quantile(warm_ms, 0.99), cfg.horizon_steps, model.n_inputs(), model.n_state(),
              quantile(warm_it, 0.5), h_end);
  return 0;
}
