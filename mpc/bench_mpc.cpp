// bench_mpc: the MPC step (warm-started receding-horizon solve) on the full paper model, in closed loop
// with the midpoint-discretised plant in the same process (no DDS: the solver's time only).
//
// Runs the closed loop twice in the same process, interleaved per repetition so that both see the same
// machine load: the solver as configured (explicit form + active-set method when the problem is small
// enough, see mpc/ocp_solver.hpp) and the GPCG-only baseline (use_explicit_form = false, the solver before
// the explicit form). Prints a table, then one JSON line: median_ms, p99_ms, horizon_steps, n_inputs,
// n_state of the configured solver, and baseline_median_ms, baseline_p99_ms, speedup_median, the energy
// withdrawn and left at the end by each (the closed loop must not get worse), and the preparation time.
// --observed-modes / --state-noise-rel feed the controller a degraded state (projected on the lowest modes,
// plus seeded Gaussian errors, the same for both solvers) to compare them away from the exact state.
// --time-constant-s T gives the plant's 28 cylinders a first-order force lag as cylinder_sim applies it in
// lockstep (the force reached at the end of each period, held over the period; no rate limit), and
// --command-delay-periods d delays each command by d periods; the measured force after each command goes to
// the controller (set_measured_force) as actuators/state does. --actuator-model lag lets the MPC predict
// with them (mpc/mpc_controller.hpp), ideal (the default) does not.
// Smooth inputs (docs/mpc.md, "Smooth inputs"): --supply-form midpoint|difference, --input-rate-weight RHO,
// --input-acceleration-weight RHO2,
// --input-filter-time-constant-s TAU_F [--input-filter-in-prediction] choose the controller's smoothing (all
// off by default); the applied commands' total variation and odd-even component are printed and in the JSON,
// and --commands-csv FILE writes them (units of u_max, one row per period). Odd-even figures, units of u_max:
// odd_even_*: |u_k-1 - 2 u_k + u_k+1| / 4 at every interior step; odd_even_free_*: the same where the three
// commands are inside the box; oscillation_*: |u_k-2 - 4 u_k-1 + 6 u_k - 4 u_k+1 + u_k+2| / 16 where the five
// commands are inside the box (the amplitude a of a (-1)^k a component exactly, zero for any cubic, so neither
// the smooth part nor a bang-bang switch counts): the figure docs/mpc.md's "Smooth inputs" table uses.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "model/building.hpp"
#include "mpc/mpc_controller.hpp"
#include "mpc/ocp_solver.hpp"

namespace {
double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

struct Run {
  std::vector<double> ms, warm_ms, iterations, sweeps;  // warm_ms: without each repetition's cold first period
  std::vector<Eigen::VectorXd> commands;  // the applied commands of the last repetition, in units of u_max
  double withdrawn_J = 0.0, final_energy_J = 0.0, construct_s = 0.0;
  int not_converged = 0;
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_mpc: MPC step time on the full paper model"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  double rate_hz = 100, horizon_s = 0.5, duration_s = 1.0, budget_ms = 1000;
  int reps = 3;
  bool skip_baseline = false;
  std::string cost = "ph";
  app.add_option("--building", building)->check(CLI::ExistingFile);
  app.add_option("--control-rate-hz", rate_hz);
  app.add_option("--horizon-s", horizon_s);
  app.add_option("--duration-s", duration_s, "simulated closed loop per repetition");
  app.add_option("--reps", reps, "closed-loop repetitions of each solver (step times pooled)")->capture_default_str();
  app.add_option("--cost", cost)->check(CLI::IsMember({"ph", "lq"}));
  app.add_option("--solve-budget-ms", budget_ms);
  app.add_flag("--skip-baseline", skip_baseline, "do not run the GPCG-only baseline");
  int observed_modes = 0;
  app.add_option("--observed-modes", observed_modes,
                 "feed the controller the state projected on this many lowest modes (0: the full state), like "
                 "an estimator on a reduced model");
  double noise_rel = 0.0;
  app.add_option("--state-noise-rel", noise_rel,
                 "Gaussian estimation error on the observed modes: displacement coordinate sigma = this x the largest "
                 "initial modal displacement, velocity coordinate sigma = omega_i x that (seeded)");
  double kkt_tol = hil::mpc::MpcConfig{}.solver.kkt_tol_rel;
  app.add_option("--kkt-tol", kkt_tol, "relative KKT tolerance of the solver");
  double plant_tau_s = 0.0;
  int delay = 0;
  std::string actuator_model = "ideal";
  app.add_option("--time-constant-s", plant_tau_s, "the plant's cylinder force lag (0: ideal actuators)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--command-delay-periods", delay, "the plant's command delay, periods (and the prediction's with lag)")
      ->check(CLI::Range(0, hil::mpc::kMaxCommandDelayPeriods));
  app.add_option("--actuator-model", actuator_model, "the prediction's actuators: ideal, or lag (the plant's tau and delay)")
      ->check(CLI::IsMember({"ideal", "lag"}));
  bool open_loop = false;
  app.add_flag("--open-loop", open_loop, "only the open-loop optimum over the run with the plant's lag (no delay), then exit");
  bool open_loop_max = false;
  app.add_flag("--open-loop-max", open_loop_max, "with --open-loop: W = 0, the pH cost is then -withdrawn (the largest withdrawal)");
  std::string supply_form = "midpoint", commands_csv;
  double rate_weight = 0.0, accel_weight = 0.0, filter_tau = 0.0;
  bool filter_in_prediction = false;
  app.add_option("--supply-form", supply_form, "the pH cost's supplied energy: midpoint (the paper's) or difference")
      ->check(CLI::IsMember({"midpoint", "difference"}));
  app.add_option("--input-rate-weight", rate_weight, "rho of the input-rate term, J per (step change / u_max)^2")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--input-acceleration-weight", accel_weight,
                 "rho2 of the input-acceleration term, J per (second difference / u_max)^2")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--input-filter-time-constant-s", filter_tau, "first-order low-pass of the command sent (0: none)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_flag("--input-filter-in-prediction", filter_in_prediction, "the OCP predicts the command filter");
  app.add_option("--commands-csv", commands_csv, "write the applied commands (u / u_max) of the last repetition");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  const auto model = hil::model::load_model(building);
  hil::mpc::MpcConfig cfg;
  cfg.control_period_s = 1.0 / rate_hz;
  cfg.horizon_steps = static_cast<int>(std::lround(horizon_s * rate_hz));
  cfg.cost = cost == "ph" ? hil::mpc::ControlCost::kSuppliedEnergy : hil::mpc::ControlCost::kQuadratic;
  cfg.mu = 1e-6;
  cfg.solve_budget_s = budget_ms * 1e-3;
  cfg.solver.kkt_tol_rel = kkt_tol;
  cfg.supply_form = supply_form == "difference" ? hil::mpc::SupplyForm::kDifference : hil::mpc::SupplyForm::kMidpoint;
  cfg.input_rate_weight_J = rate_weight;
  cfg.input_acceleration_weight_J = accel_weight;
  cfg.input_filter_time_constant_s = filter_tau;
  cfg.input_filter_in_prediction = filter_in_prediction;
  if (actuator_model == "lag") {
    cfg.actuator_time_constants_s.assign(static_cast<size_t>(model.n_inputs()), plant_tau_s);
    cfg.command_delay_periods = delay;
  }
  const double plant_a = plant_tau_s > 0.0 ? std::exp(-1.0 / (rate_hz * plant_tau_s)) : 0.0;
  const double h = cfg.control_period_s;
  const auto plant = hil::model::discretise_midpoint(model, h);
  const int steps = static_cast<int>(std::lround(duration_s * rate_hz));
  hil::mpc::OcpSpec modal_spec;
  modal_spec.n_steps = 1;
  modal_spec.explicit_max_variables = 0;
  const hil::mpc::ModalOcp modal(model, modal_spec);  // for the modal projection only
  const Eigen::VectorXd z0 = modal.to_modal(model.x0);
  const double z0_scale = z0.tail(modal.n_modes()).cwiseAbs().maxCoeff();
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> ges(model.K, model.M, Eigen::EigenvaluesOnly);
  const Eigen::VectorXd omega2 = ges.eigenvalues().cwiseMax(0.0);
  std::mt19937 rng(7);
  std::normal_distribution<double> gauss(0.0, 1.0);
  auto observe = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
    if (observed_modes <= 0 && noise_rel <= 0.0) return x;
    Eigen::VectorXd z = modal.to_modal(x);
    const int n = modal.n_modes();
    const int observed = observed_modes > 0 ? std::min(observed_modes, n) : n;
    for (int i = observed; i < n; ++i) z[i] = z[n + i] = 0.0;
    for (int i = 0; i < observed && noise_rel > 0.0; ++i) {
      z[n + i] += noise_rel * z0_scale * gauss(rng);
      z[i] += noise_rel * z0_scale * std::sqrt(omega2[i]) * gauss(rng);
    }
    return modal.from_modal(z);
  };

  auto run = [&](bool explicit_form, Run& r) {
    rng.seed(7);  // the same estimation errors for both solvers
    hil::mpc::MpcConfig c = cfg;
    c.solver.use_explicit_form = explicit_form;
    const auto tc = std::chrono::steady_clock::now();
    hil::mpc::MpcController mpc(model, c);
    r.construct_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tc).count();
    Eigen::VectorXd x = model.x0;
    r.withdrawn_J = 0.0;
    r.commands.clear();
    // The cylinders: F(s) after command s; the force acting over period k is F(k - d) (zero before).
    std::vector<Eigen::VectorXd> after;
    Eigen::VectorXd f = Eigen::VectorXd::Zero(model.n_inputs());
    for (int k = 0; k < steps; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto step = mpc.step(observe(x));
      r.ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (k > 0) r.warm_ms.push_back(r.ms.back());
      r.iterations.push_back(step.solution.iterations);
      r.sweeps.push_back(step.solution.hessian_products);
      r.not_converged += !step.solution.converged;
      r.commands.push_back(step.force_N.cwiseQuotient(model.u_max));
      f = plant_a * f + (1.0 - plant_a) * step.force_N;
      after.push_back(f);
      mpc.set_measured_force(static_cast<uint64_t>(k), f);
      const Eigen::VectorXd acting = k >= delay ? after[static_cast<size_t>(k - delay)]
                                                : Eigen::VectorXd::Zero(model.n_inputs()).eval();
      const Eigen::VectorXd x1 = plant.step(x, acting);
      r.withdrawn_J -= hil::model::midpoint_step_energy(model, h, x, x1, acting).supplied_J;
      x = x1;
    }
    r.final_energy_J = hil::model::hamiltonian(model, x);
  };
  if (open_loop) {
    // The open-loop optimum over the whole run with the plant's lag and ideal prediction = plant (GPCG on
    // N = duration x rate steps): the most a controller within the limits can withdraw on this grid.
    hil::mpc::OcpSpec ol;
    ol.h_s = h;
    ol.n_steps = steps;
    ol.cost = cfg.cost;
    ol.mu = cfg.mu;
    ol.explicit_max_variables = 0;
    // W = 0: J = H(x_N) - H(x_0) + dissipated = -withdrawn, so the optimum is the largest withdrawal.
    if (open_loop_max) ol.weight = hil::mpc::StateWeight::zero();
    ol.actuator_time_constants_s.assign(static_cast<size_t>(model.n_inputs()), plant_tau_s);
    const hil::mpc::ModalOcp ocp(model, ol);
    const auto sol = hil::mpc::OcpSolver(ocp).solve(model.x0);
    const Eigen::MatrixXd F = ocp.acting_forces(sol.v);
    Eigen::VectorXd x = model.x0;
    double withdrawn = 0.0;
    for (int k = 0; k < steps; ++k) {
      const Eigen::VectorXd x1 = plant.step(x, F.col(k));
      withdrawn -= hil::model::midpoint_step_energy(model, h, x, x1, F.col(k)).supplied_J;
      x = x1;
    }
    std::printf("open-loop optimum over %d steps, tau %.3f s: withdrawn %.4f J, H(end) %.4g J (%s, %.2f s)\n", steps,
                plant_tau_s, withdrawn, hil::model::hamiltonian(model, x), sol.status.c_str(), sol.solve_s);
    return 0;
  }
  Run fast, base;
  for (int rep = 0; rep < reps; ++rep) {
    run(true, fast);
    if (!skip_baseline) run(false, base);
  }
  auto report = [&](const char* name, const Run& r) {
    std::printf("  %-34s median %7.3f ms, p99 %7.3f ms, max %7.3f ms; median iterations %.0f, sweeps %.0f; "
                "withdrawn %.4f J, H(end) %.4g J; not converged %d; controller set-up %.3f s\n",
                name, quantile(r.ms, 0.5), quantile(r.ms, 0.99), quantile(r.ms, 1.0), quantile(r.iterations, 0.5),
                quantile(r.sweeps, 0.5), r.withdrawn_J, r.final_energy_J, r.not_converged, r.construct_s);
  };
  std::printf("MPC step, full model: n_state %d, %d inputs, horizon %d steps of %.1f ms, %d periods x %d reps, "
              "KKT tolerance %.0e\n",
              model.n_state(), model.n_inputs(), cfg.horizon_steps, h * 1e3, steps, reps, kkt_tol);
  report("explicit form + active set:", fast);
  if (!skip_baseline) {
    report("baseline (GPCG only):", base);
    std::printf("  speed-up of the median: %.1fx, of the p99: %.1fx\n", quantile(base.ms, 0.5) / quantile(fast.ms, 0.5),
                quantile(base.ms, 0.99) / quantile(fast.ms, 0.99));
  }
  // Smoothness of the applied commands (docs/mpc.md, "Benchmark (bench_mpc)"), in units of u_max: total
  // variation sum_k |u_k+1 - u_k| per input (mean over the inputs), and the odd-even component
  // |u_k-1 - 2 u_k + u_k+1| / 4 (= a for a pure (-1)^k a; O(h^2) for smooth inputs), max and RMS over k, i.
  // The free-only figures leave out the steps where one of the three commands is at a bound (a bang-bang
  // switch -1 -> +1 has |u_k-1 - 2 u_k + u_k+1| / 4 = 0.5 without any oscillation).
  double tv = 0.0, oe_max = 0.0, oe_sq = 0.0, free_max = 0.0, free_sq = 0.0;
  int oe_n = 0, free_n = 0;
  const auto& u = fast.commands;
  for (size_t k = 0; k + 1 < u.size(); ++k) tv += (u[k + 1] - u[k]).cwiseAbs().sum();
  tv /= model.n_inputs();
  constexpr double kAtBound = 1.0 - 1e-9;
  for (size_t k = 1; k + 1 < u.size(); ++k) {
    const Eigen::VectorXd e = 0.25 * (u[k - 1] - 2.0 * u[k] + u[k + 1]);
    oe_max = std::max(oe_max, e.cwiseAbs().maxCoeff());
    oe_sq += e.squaredNorm();
    oe_n += static_cast<int>(e.size());
    for (int i = 0; i < e.size(); ++i) {
      if (std::abs(u[k - 1](i)) >= kAtBound || std::abs(u[k](i)) >= kAtBound || std::abs(u[k + 1](i)) >= kAtBound)
        continue;
      free_max = std::max(free_max, std::abs(e(i)));
      free_sq += e(i) * e(i);
      ++free_n;
    }
  }
  double osc_max = 0.0, osc_sq = 0.0;
  int osc_n = 0;
  for (size_t k = 2; k + 2 < u.size(); ++k)
    for (int i = 0; i < model.n_inputs(); ++i) {
      bool inside = true;
      for (size_t j = k - 2; j <= k + 2; ++j) inside &= std::abs(u[j](i)) < kAtBound;
      if (!inside) continue;
      const double e = (u[k - 2](i) - 4.0 * u[k - 1](i) + 6.0 * u[k](i) - 4.0 * u[k + 1](i) + u[k + 2](i)) / 16.0;
      osc_max = std::max(osc_max, std::abs(e));
      osc_sq += e * e;
      ++osc_n;
    }
  const double osc_rms = osc_n > 0 ? std::sqrt(osc_sq / osc_n) : 0.0;
  const double oe_rms = oe_n > 0 ? std::sqrt(oe_sq / oe_n) : 0.0;
  const double free_rms = free_n > 0 ? std::sqrt(free_sq / free_n) : 0.0;
  std::printf("  commands: total variation %.3f u_max per input, odd-even component max %.4f, RMS %.4f u_max; "
              "inside the box (%d of %d): max %.4f, RMS %.4f u_max\n",
              tv, oe_max, oe_rms, free_n, oe_n, free_max, free_rms);
  std::printf("  odd-even oscillation (4th difference / 16, five commands inside the box, %d of %d): max %.5f, "
              "RMS %.6f u_max\n",
              osc_n, oe_n, osc_max, osc_rms);
  if (!commands_csv.empty()) {
    std::ofstream csv(commands_csv);
    csv << "k";
    for (int i = 0; i < model.n_inputs(); ++i) csv << ",u" << i;
    csv << "\n";
    csv.precision(9);
    for (size_t k = 0; k < u.size(); ++k) {
      csv << k;
      for (int i = 0; i < u[k].size(); ++i) csv << "," << u[k](i);
      csv << "\n";
    }
  }
  // The figures to the digits printf gave them before (idl/json.hpp); the baseline's 0 when skipped.
  using hil::json::significant;
  hil::Json j;
  j["median_ms"] = significant(quantile(fast.ms, 0.5), 6);
  j["p99_ms"] = significant(quantile(fast.ms, 0.99), 6);
  j["warm_median_ms"] = significant(quantile(fast.warm_ms, 0.5), 6);
  j["warm_p99_ms"] = significant(quantile(fast.warm_ms, 0.99), 6);
  j["horizon_steps"] = cfg.horizon_steps;
  j["n_inputs"] = model.n_inputs();
  j["n_state"] = model.n_state();
  j["median_iterations"] = significant(quantile(fast.iterations, 0.5), 6);
  j["final_energy_J"] = significant(fast.final_energy_J, 6);
  j["withdrawn_J"] = significant(fast.withdrawn_J, 8);
  j["not_converged"] = fast.not_converged;
  j["setup_s"] = hil::json::rounded(fast.construct_s, 4);
  j["baseline_median_ms"] = skip_baseline ? 0.0 : significant(quantile(base.ms, 0.5), 6);
  j["baseline_p99_ms"] = skip_baseline ? 0.0 : significant(quantile(base.ms, 0.99), 6);
  j["speedup_median"] = skip_baseline ? 0.0 : significant(quantile(base.ms, 0.5) / quantile(fast.ms, 0.5), 4);
  j["baseline_withdrawn_J"] = skip_baseline ? 0.0 : significant(base.withdrawn_J, 8);
  j["baseline_final_energy_J"] = skip_baseline ? 0.0 : significant(base.final_energy_J, 6);
  j["reps"] = reps;
  j["input_total_variation"] = significant(tv, 6);
  j["odd_even_max"] = significant(oe_max, 6);
  j["odd_even_rms"] = significant(oe_rms, 6);
  j["odd_even_free_max"] = significant(free_max, 6);
  j["odd_even_free_rms"] = significant(free_rms, 6);
  j["oscillation_max"] = significant(osc_max, 6);
  j["oscillation_rms"] = significant(osc_rms, 6);
  j["odd_even_free_fraction"] = significant(oe_n > 0 ? static_cast<double>(free_n) / oe_n : 0.0, 4);
  j["supply_form"] = supply_form;
  j["input_rate_weight_J"] = rate_weight;
  j["input_acceleration_weight_J"] = accel_weight;
  j["input_filter_time_constant_s"] = filter_tau;
  j["input_filter_in_prediction"] = filter_in_prediction;
  j["plant_time_constant_s"] = plant_tau_s;
  j["command_delay_periods"] = delay;
  j["actuator_model"] = actuator_model;
  std::printf("%s\n", hil::json::dump(j).c_str());
  return 0;
}
