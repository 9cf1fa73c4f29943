// bench_estimator_load: the estimators' error under continuous excitation, with and without the unknown-load
// states (docs/estimator.md "Unknown loads"), in one process: the full model from rest (or the building's
// initial state) stepped by the midpoint rule at the sensor period under plant_sim's own loads (the same
// --wind-field / --ground / --gust / --wind-csv options and seed, plant_sim/load_options.hpp), sensors with
// seeded noise, open loop (no cylinder force, or random known forces with --input-force-N), and every
// configuration of the estimator fed the same frames. Errors per estimate (at the control rate) against the
// simulated truth: RMS over the DOFs of the displacement error (the launcher's estimation_error_below_m) and
// of the velocity error, then their RMS and peak over the estimates from --from-s on, and the largest error
// of any DOF. Configurations: --unknown-load none (the baseline, unless --skip-baseline) and the one the
// --unknown-load* options give, for every --sweep-rate-psd value if given. Last line: one JSON object.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "estimator/estimator_options.hpp"
#include "estimator/kalman_filter.hpp"
#include "estimator/mhe.hpp"
#include "estimator/simulation.hpp"
#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "model/building.hpp"
#include "plant_sim/load_options.hpp"

namespace {
namespace est = hil::estimator;

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

struct Figures {
  double rms_m = 0.0, peak_m = 0.0, max_abs_m = 0.0;      // displacement error
  double peak_t_s = 0.0;                                   // when the displacement error peaked
  double rms_v = 0.0, peak_v = 0.0;                        // velocity error, m/s
  double load_rms_error = -1.0;                            // ground: RMS of a_g's estimate error, m/s^2
  double median_ms = 0.0;
  double mean_passes = 0.0;                                // MHE: reweighting passes per estimate
  int n_state = 0;
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_estimator_load: estimation error under wind or ground motion, with and without unknown loads"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  double duration_s = 15.0;
  uint64_t seed = 1;
  uint64_t sensor_seed = 1;
  std::string method = "mhe";
  double from_s = 0.0;
  double input_force_N = 0.0;
  int frames_per_estimate = 10;
  bool skip_baseline = false;
  std::vector<double> sweep;
  est::EstimationModelOptions eo;
  est::MheOptions mo;
  hil::plant::LoadOptions lo;
  est::UnknownLoadCli ul;
  app.add_option("--building", building, "building file");
  app.add_option("--duration-s", duration_s, "simulated time");
  app.add_option("--seed", seed, "the loads' seed (plant_sim --seed)");
  app.add_option("--sensor-seed", sensor_seed, "the sensor noise's seed");
  app.add_option("--method", method, "mhe | kf | both")->check(CLI::IsMember({"mhe", "kf", "both"}));
  app.add_option("--from-s", from_s, "errors over the estimates from this time on");
  app.add_option("--input-force-N", input_force_N, "random known cylinder forces, held 10 ms (0: none)");
  app.add_option("--frames-per-estimate", frames_per_estimate, "sensor frames per control period");
  app.add_option("--window", mo.window, "MHE window in frames");
  app.add_option("--process-noise", eo.process_noise_N2s, "PSD of the unknown force on every DOF, N^2 s");
  app.add_option("--reduced-order", eo.reduced_modes, "kept modes");
  app.add_flag("--skip-baseline", skip_baseline, "do not run --unknown-load none");
  app.add_option("--sweep-rate-psd", sweep, "run the unknown-load configuration with each of these rate PSDs")
      ->delimiter(',');
  hil::plant::add_load_options(app, lo);
  est::add_unknown_load_options(app, ul);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  const auto model = hil::model::load_model(building);
  const auto loads = hil::plant::make_loads(model, lo, seed);
  const int n_dof = model.n_dof();
  est::SimulationOptions so;
  so.duration_s = duration_s;
  so.seed = sensor_seed;
  so.input_force_N = input_force_N;
  so.sample_period_s = eo.sample_period_s;
  // The ground acceleration itself, for the load estimate's error (the ground pattern's signal).
  const hil::plant::ExternalLoad* ground = nullptr;
  for (const auto& l : loads)
    if (dynamic_cast<const hil::plant::GroundMotionLoad*>(l.get())) ground = l.get();
  if (!loads.empty())
    so.external_force_N = [&](double t) {
      Eigen::VectorXd f = Eigen::VectorXd::Zero(n_dof);
      for (const auto& l : loads) {
        Eigen::VectorXd s(l->n_signals());
        l->signals(t, s);
        f += l->pattern() * s;
      }
      return f;
    };
  const Eigen::VectorXd x0 = lo.initial_state == "rest" ? Eigen::VectorXd::Zero(model.n_state()) : model.x0;
  const auto run = est::simulate_sensors(model, x0, so);
  const Eigen::MatrixXd Minv = model.M.inverse();

  // The response's own scale: RMS over DOFs and estimates of the displacement.
  double resp = 0.0;
  int resp_n = 0;
  for (size_t k = 0; k < run.frames.size(); k += static_cast<size_t>(frames_per_estimate)) {
    if (run.t_s[k] < from_s) continue;
    resp += run.x_true[k].tail(n_dof).squaredNorm() / n_dof;
    ++resp_n;
  }
  resp = std::sqrt(resp / std::max(resp_n, 1));

  std::vector<est::EstimationModelOptions::UnknownLoad> configs;
  if (!skip_baseline) configs.push_back({});
  const auto variant = ul.resolve();
  if (variant.kind != est::EstimationModelOptions::UnknownLoad::Kind::kNone) {
    if (sweep.empty()) configs.push_back(variant);
    for (double psd : sweep) {
      auto v = variant;
      v.rate_psd = psd;
      configs.push_back(v);
    }
  }
  std::vector<std::string> methods;
  if (method == "both") methods = {"kf", "mhe"};
  else methods = {method};

  std::printf("%zu frames, %zu loads, response RMS displacement %.4g m (from %.2f s)\n", run.frames.size(),
              loads.size(), resp, from_s);
  hil::Json out;
  out["response_rms_m"] = resp;
  out["duration_s"] = duration_s;
  hil::Json rows = hil::Json::array();
  for (const auto& c : configs) {
    auto options = eo;
    options.unknown_load = c;
    const auto em = est::make_estimation_model(model, options);
    for (const auto& m : methods) {
      auto estimator = est::make_estimator(m, em, mo);
      Figures f;
      f.n_state = em.n();
      double sq = 0.0, sv = 0.0, sl = 0.0;
      int count = 0;
      std::vector<double> ms;
      for (size_t k = 0; k < run.frames.size(); ++k) {
        estimator->add_frame(run.frames[k]);
        if (k % static_cast<size_t>(frames_per_estimate) != 0) continue;
        const auto e = estimator->estimate();
        ms.push_back(e.solve_us * 1e-3);
        f.mean_passes += e.iterations;
        if (run.t_s[k] < from_s) continue;
        const Eigen::VectorXd dq = e.x_full.tail(n_dof) - run.x_true[k].tail(n_dof);
        const Eigen::VectorXd dv = Minv * (e.x_full.head(n_dof) - run.x_true[k].head(n_dof));
        const double eq = std::sqrt(dq.squaredNorm() / n_dof), ev = std::sqrt(dv.squaredNorm() / n_dof);
        sq += eq * eq;
        sv += ev * ev;
        if (eq > f.peak_m) {
          f.peak_m = eq;
          f.peak_t_s = run.t_s[k];
        }
        f.peak_v = std::max(f.peak_v, ev);
        f.max_abs_m = std::max(f.max_abs_m, dq.cwiseAbs().maxCoeff());
        if (ground && c.kind == est::EstimationModelOptions::UnknownLoad::Kind::kGround) {
          Eigen::VectorXd s(1);
          ground->signals(run.t_s[k], s);
          sl += std::pow(e.loads(0) - s(0), 2);
        }
        ++count;
      }
      f.rms_m = std::sqrt(sq / std::max(count, 1));
      f.rms_v = std::sqrt(sv / std::max(count, 1));
      if (sl > 0.0) f.load_rms_error = std::sqrt(sl / count);
      f.median_ms = quantile(ms, 0.5);
      f.mean_passes /= std::max<size_t>(ms.size(), 1);
      const char* kind = est::unknown_load_name(c.kind);
      std::printf("%-3s unknown-load %-6s count %d psd %-8.3g tau %-5.3g states %2d: displacement RMS %.4g m peak %.4g m "
                  "(%.2f s) max %.4g m, velocity RMS %.4g m/s peak %.4g m/s, solve median %.3f ms, %.2f passes",
                  m.c_str(), kind, c.kind == est::EstimationModelOptions::UnknownLoad::Kind::kNone ? 0 : c.count,
                  c.kind == est::EstimationModelOptions::UnknownLoad::Kind::kNone ? 0.0 : c.rate_psd, c.time_constant_s,
                  f.n_state, f.rms_m, f.peak_m, f.peak_t_s, f.max_abs_m, f.rms_v, f.peak_v, f.median_ms,
                  m == "mhe" ? f.mean_passes : 0.0);
      if (f.load_rms_error >= 0.0) std::printf(", a_g error RMS %.3g m/s^2", f.load_rms_error);
      std::printf("\n");
      std::fflush(stdout);
      hil::Json r;
      r["method"] = m;
      r["unknown_load"] = kind;
      r["count"] = c.count;
      r["rate_psd"] = c.rate_psd;
      r["time_constant_s"] = c.time_constant_s;
      r["states"] = f.n_state;
      r["displacement_rms_m"] = f.rms_m;
      r["displacement_peak_m"] = f.peak_m;
      r["displacement_peak_t_s"] = f.peak_t_s;
      r["displacement_max_abs_m"] = f.max_abs_m;
      r["velocity_rms_mps"] = f.rms_v;
      r["velocity_peak_mps"] = f.peak_v;
      r["solve_median_ms"] = f.median_ms;
      if (m == "mhe") r["mean_passes"] = f.mean_passes;
      if (f.load_rms_error >= 0.0) r["ground_acceleration_rms_error_mps2"] = f.load_rms_error;
      rows.push_back(r);
    }
  }
  out["runs"] = rows;
  std::printf("%s\n", hil::json::dump(out).c_str());
  return 0;
}
