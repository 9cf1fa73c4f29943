// bench_estimator: time per MHE step (one estimate() at the control rate: the window solve) and per Kalman
// filter step (one add_frame) on the paper tower's reduced model, in the paper's scenario (wind deflection,
// free decay, seeded sensor noise at 1 kHz, estimates at 100 Hz from the guess x = 0), for each of Ceres'
// linear solvers the MHE can use. Last line: one JSON object with mhe_median_ms, mhe_p99_ms, kf_median_ms
// (the default linear solver), the figures per solver, and the MHE's displacement error against the truth
// (RMS over the DOFs per estimate, the median over the runs): first_error_um of the first estimate,
// error_0_200ms_um the RMS over the estimates up to 0.2 s.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "estimator/estimator_options.hpp"
#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "estimator/simulation.hpp"
#include "model/building.hpp"

namespace {
double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_estimator: MHE and Kalman filter step times on the paper tower"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  int runs = 3;
  double spike_fraction = 0.0;
  hil::estimator::EstimationModelOptions eo;
  hil::estimator::MheOptions mo;
  int frames_per_estimate = 10;
  app.add_option("--building", building, "building file");
  app.add_option("--runs", runs, "seeded 1 s scenarios per solver");
  app.add_option("--spikes", spike_fraction, "fraction of readings replaced by 50-sigma spikes");
  app.add_option("--reduced-order", eo.reduced_modes, "kept modes");
  app.add_option("--static-correction", eo.static_correction, "on | off: the static-correction shapes");
  app.add_option("--truncated-response", eo.truncated_response, "on | off: the truncated modes' forced response");
  app.add_option("--first-frame-estimate", eo.first_frame_estimate,
                 "on | off: the first frame's state by least squares over the full model's modes");
  app.add_option("--first-frame-force-std", eo.first_frame_force_std_N, "the first frame's prior: nodal force std, N");
  app.add_option("--first-frame-moment-std", eo.first_frame_moment_std_Nm, "the first frame's prior: nodal moment std, N m");
  std::string initial_prior = "flexibility";
  app.add_option("--initial-prior", initial_prior, "flexibility | uniform");
  app.add_option("--window", mo.window, "MHE window in frames");
  app.add_option("--frames-per-estimate", frames_per_estimate, "sensor frames per control period");
  app.add_option("--max-passes", mo.max_iterations, "MHE reweighting passes per solve");
  hil::estimator::UnknownLoadCli unknown_load;
  hil::estimator::add_unknown_load_options(app, unknown_load);  // default none: the figures as before
  bool skip_dense = false;
  app.add_flag("--skip-dense", skip_dense, "measure only the default (sparse) linear solver");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  eo.initial_prior = hil::estimator::parse_initial_prior(initial_prior);
  eo.unknown_load = unknown_load.resolve();
  const auto model = hil::model::load_model(building);
  const auto em = hil::estimator::make_estimation_model(model, eo);
  struct Result { std::string solver; double median_ms, p99_ms; };
  std::vector<Result> results;
  std::vector<double> kf_ms;
  std::vector<hil::estimator::MheLinearSolver> solvers{hil::estimator::MheLinearSolver::kSparseNormalCholesky};
  if (!skip_dense) solvers.push_back(hil::estimator::MheLinearSolver::kDenseNormalCholesky);
  std::vector<double> passes;
  // Displacement error of the default solver's estimates against the truth: RMS over the DOFs per estimate
  // (as the launcher's estimation_error_below_m), the first estimate's and the RMS over those up to 0.2 s.
  std::vector<double> first_error_m, early_error_m;
  const int n_dof = model.n_dof();
  for (auto solver : solvers) {
    std::vector<double> mhe_ms;
    for (int r = 0; r < runs; ++r) {
      hil::estimator::SimulationOptions so;
      so.seed = 100 + static_cast<uint64_t>(r);
      so.spike_fraction = spike_fraction;
      so.sample_period_s = eo.sample_period_s;
      const auto run = hil::estimator::simulate_sensors(model, model.x0, so);
      auto options = mo;
      options.linear_solver = solver;
      hil::estimator::MovingHorizonEstimator mhe(em, options);
      hil::estimator::SteadyStateKalmanFilter kf(em);
      double early_sum = 0.0;
      int early_count = 0;
      for (size_t k = 0; k < run.frames.size(); ++k) {
        mhe.add_frame(run.frames[k]);
        kf.add_frame(run.frames[k]);
        const auto e = kf.estimate();
        if (solver == hil::estimator::MheLinearSolver::kSparseNormalCholesky) kf_ms.push_back(e.solve_us * 1e-3);
        if (k % static_cast<size_t>(frames_per_estimate) == 0) {
          const auto e = mhe.estimate();
          mhe_ms.push_back(e.solve_us * 1e-3);
          passes.push_back(e.iterations);
          if (solver == hil::estimator::MheLinearSolver::kSparseNormalCholesky && run.t_s[k] <= 0.2 + 1e-9) {
            const double err = std::sqrt(
                (e.x_full.tail(n_dof) - run.x_true[k].tail(n_dof)).squaredNorm() / static_cast<double>(n_dof));
            if (k == 0) first_error_m.push_back(err);
            early_sum += err * err;
            ++early_count;
          }
        }
      }
      if (early_count) early_error_m.push_back(std::sqrt(early_sum / early_count));
    }
    results.push_back({hil::estimator::linear_solver_name(solver), quantile(mhe_ms, 0.5), quantile(mhe_ms, 0.99)});
    std::printf("mhe %-24s median %.3f ms  p99 %.3f ms  (%zu steps, window %d, reduced state %d, %d sensors)\n",
                results.back().solver.c_str(), results.back().median_ms, results.back().p99_ms, mhe_ms.size(),
                mo.window, em.n(), em.n_sensors());
  }
  if (results.size() < 2) results.push_back({"dense_normal_cholesky", -1.0, -1.0});  // not measured
  std::printf("mhe reweighting passes: median %.0f, p99 %.0f, max %.0f\n", quantile(passes, 0.5), quantile(passes, 0.99),
              quantile(passes, 1.0));
  std::printf("kf  median %.4f ms  p99 %.4f ms per frame\n", quantile(kf_ms, 0.5), quantile(kf_ms, 0.99));
  std::printf("mhe displacement error (RMS over the DOFs): first estimate median %.2f um, RMS 0-0.2 s median %.2f um "
              "(%zu runs)\n",
              quantile(first_error_m, 0.5) * 1e6, quantile(early_error_m, 0.5) * 1e6, first_error_m.size());
  // The figures to the decimals printf gave them before (idl/json.hpp); -1: not measured.
  using hil::json::rounded;
  hil::Json j;
  j["mhe_median_ms"] = rounded(results[0].median_ms, 4);
  j["mhe_p99_ms"] = rounded(results[0].p99_ms, 4);
  j["kf_median_ms"] = rounded(quantile(kf_ms, 0.5), 5);
  j["kf_p99_ms"] = rounded(quantile(kf_ms, 0.99), 5);
  j["mhe_dense_normal_cholesky_median_ms"] = rounded(results[1].median_ms, 4);
  j["mhe_dense_normal_cholesky_p99_ms"] = rounded(results[1].p99_ms, 4);
  j["first_error_um"] = rounded(quantile(first_error_m, 0.5) * 1e6, 2);
  j["error_0_200ms_um"] = rounded(quantile(early_error_m, 0.5) * 1e6, 2);
  j["window"] = mo.window;
  j["reduced_state"] = em.n();
  j["n_sensors"] = em.n_sensors();
  j["spike_fraction"] = rounded(spike_fraction, 3);
  std::printf("%s\n", hil::json::dump(j).c_str());
  return 0;
}
