// bench_scaling: how the testbench's costs grow with the building (docs/scaling.md). For each building (default
// the paper's 6-storey tower and the generated 12-, 24- and 48-storey towers, deploy/buildings/), in ONE run:
//
//   assembly      assemble_model of the parsed file (model library), ms
//   modal         modal_analysis: the dense generalised eigenproblem K v = w^2 M v (model library), ms
//   plant         PlantLoop + PlantIntegrator (plant_sim's defaults: CVODES in modal coordinates) in lockstep at
//                 1 kHz sensors, 100 Hz forces from an instant collocated responder (bench_plant's case "fast":
//                 forces change every tick); real-time factor = simulated s / CPU s, and its set-up
//   MHE           MovingHorizonEstimator at the estimator library's defaults (12 modes, window 10, Huber,
//                 sparse normal Cholesky) on seeded simulated sensors at 1 kHz (free decay from x0), one estimate
//                 per 10 frames: median and p99 of estimate() after the first two (the window's start-up), ms,
//                 and the estimation model's set-up
//   MPC           MpcController at the mpc process's defaults (100 Hz, horizon 0.5 s = 50 steps, pH cost, W = Q,
//                 KKT 1e-6) but with a 1 s solve budget so that the step's full cost is measured, in closed loop
//                 with the midpoint plant: preparation (constructor), the cold first step, warm steps (median, p99);
//                 and the warm step with GPCG only (the explicit form switched off), one method at every size
//   OCP           the paper's open-loop problem (T = 1 s, h = 1/300 s, N = 300, W = Q, pH cost, KKT 1e-9;
//                 mpc/ocp_solver.hpp) from x0: preparation (ModalOcp) and solve
//
// Every figure is CPU time of the bench's one thread (the real-time factor: simulated s per CPU s), so that other
// load on a shared machine changes them little; wall time would be higher by the machine's load.
// The cheap figures (assembly, modal) repeat interleaved over the buildings, so that a change of the machine's
// load hits every size alike; the others run building by building, repeated while within their time cap.
// Medians. Ratios are to the first building (the 6-storey baseline). A figure whose time at the next size,
// extrapolated from the sizes before it (the fitted power law), would exceed --budget-s is not run and
// printed "not run: <reason>". The growth exponent of each figure is the least-squares slope of log(value)
// over log(storeys). The last line is one JSON object (also written to --json FILE for
// deploy/scaling/plot_scaling.py).
#include <malloc.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "estimator/estimation_model.hpp"
#include "estimator/mhe.hpp"
#include "estimator/simulation.hpp"
#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "model/building.hpp"
#include "model/reduction.hpp"
#include "mpc/mpc_controller.hpp"
#include "mpc/ocp.hpp"
#include "mpc/ocp_solver.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/plant_loop.hpp"
#include "plant_sim/sensors.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
// CPU time of the calling thread: every figure is measured in it (all of this code runs on one thread; Ceres is
// set to one thread by the MHE), so that the other load of a shared machine does not enter the figures.
double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}
double median(const std::vector<double>& v) { return quantile(v, 0.5); }

// The plant's peer, in process: answers each control tick's frame at once with collocated stroke feedback
// (force_i = clamp(-gain * reading_i); the generated towers and the paper file list the strokes first), so the
// forces change every tick. The same case as bench_plant's "fast".
class InstantResponder final : public hil::plant::PlantIo {
 public:
  InstantResponder(const hil::model::PhModel& model, uint64_t period_ns) : model_(model), period_ns_(period_ns) {}
  void publish_sensors(const hil::msg::SensorFrame& f) override {
    if (f.stamp_ns() % period_ns_ != 0) return;
    hil::plant::ForceInput in;
    in.stamp_ns = f.stamp_ns();
    in.seq = f.seq();
    in.force_N.resize(static_cast<size_t>(model_.n_inputs()));
    for (int i = 0; i < model_.n_inputs(); ++i) {
      const double v = f.values().empty() ? 0.0 : f.values()[static_cast<size_t>(i) % f.values().size()];
      in.force_N[static_cast<size_t>(i)] = std::clamp(-kGain_N_per_m * v, -model_.u_max[i], model_.u_max[i]);
    }
    queue_.push_back(std::move(in));
  }
  void publish_truth(const hil::msg::PlantTruth&) override {}
  void publish_health(const hil::msg::HealthEvent&) override {}
  bool next_force_input(hil::plant::ForceInput& in, std::chrono::nanoseconds) override {
    if (queue_.empty()) return false;
    in = std::move(queue_.front());
    queue_.pop_front();
    return true;
  }
  bool next_fault(hil::msg::FaultCommand&) override { return false; }

 private:
  static constexpr double kGain_N_per_m = 2e7;
  const hil::model::PhModel& model_;
  uint64_t period_ns_;
  std::deque<hil::plant::ForceInput> queue_;
};

struct Size {
  std::string path;
  int storeys = 0;
  hil::model::Building building;
  hil::model::PhModel model;
};

// Storeys = distinct node levels above the lowest.
int storeys_of(const hil::model::Building& b) {
  std::set<long long> z;
  for (const auto& p : b.nodes) z.insert(std::llround(p.z() * 1e6));
  return static_cast<int>(z.size()) - 1;
}

struct Figure {
  std::string key, label, unit;
  std::vector<double> value;       // per size; NAN = not run
  std::vector<std::string> note;   // per size: why not run
  std::vector<double> cost_s;      // per size: wall time the measurement took (for the extrapolation)
};

// Least-squares slope and intercept of log(y) over log(x) on the finite positive points.
std::optional<std::pair<double, double>> loglog_fit(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (size_t i = 0; i < x.size() && i < y.size(); ++i) {
    if (!(std::isfinite(y[i]) && y[i] > 0 && x[i] > 0)) continue;
    const double lx = std::log(x[i]), ly = std::log(y[i]);
    sx += lx, sy += ly, sxx += lx * lx, sxy += lx * ly, ++n;
  }
  if (n < 2) return std::nullopt;
  const double d = n * sxx - sx * sx;
  if (std::abs(d) < 1e-12) return std::nullopt;
  const double slope = (n * sxy - sx * sy) / d;
  return std::make_pair(slope, (sy - slope * sx) / n);
}

class Bench {
 public:
  Bench(std::vector<Size>& sizes, double budget_s) : sizes_(sizes), budget_s_(budget_s) {}

  Figure& figure(const std::string& key, const std::string& label, const std::string& unit) {
    figures_.push_back({key, label, unit, std::vector<double>(sizes_.size(), NAN),
                        std::vector<std::string>(sizes_.size()), std::vector<double>(sizes_.size(), NAN)});
    return figures_.back();
  }
  std::deque<Figure>& figures() { return figures_; }

  // Whether to run a measurement whose earlier sizes cost `cost_s`: the power law fitted to them (exponent 3 from
  // a single size) extrapolated to size i. Empty: run; else the reason not to.
  std::string skip_reason(const std::vector<double>& cost_s, size_t i) const {
    std::vector<double> x, y;
    for (size_t k = 0; k < i; ++k)
      if (std::isfinite(cost_s[k])) x.push_back(sizes_[k].storeys), y.push_back(cost_s[k]);
    if (x.empty()) return "";
    double predicted;
    const auto fit = loglog_fit(x, y);
    if (fit && fit->first > 0)
      predicted = std::exp(fit->second) * std::pow(sizes_[i].storeys, fit->first);
    else
      predicted = y.back() * std::pow(sizes_[i].storeys / x.back(), 3.0);
    if (predicted <= budget_s_) return "";
    char b[160];
    std::snprintf(b, sizeof b, "not run: extrapolated %.0f s > budget %.0f s (--budget-s)", predicted, budget_s_);
    return b;
  }

 private:
  std::vector<Size>& sizes_;
  double budget_s_;
  std::deque<Figure> figures_;  // stable references
};

struct Settings {
  int reps = 5;               // repetitions of the cheap figures
  double rep_cap_s = 20.0;    // repeat an expensive measurement only while its total stays below this
  double plant_duration_s = 1.0;
  double mhe_duration_s = 1.0;
  double mpc_duration_s = 0.5;
};

void measure_model(Bench& bench, std::vector<Size>& sizes, const Settings& s) {
  Figure& asm_ms = bench.figure("assembly_ms", "assembly (assemble_model)", "ms");
  Figure& modal_ms = bench.figure("modal_ms", "modal analysis (dense eigenproblem)", "ms");
  std::vector<std::vector<double>> a(sizes.size()), m(sizes.size());
  for (int r = 0; r < s.reps; ++r) {
    for (size_t i = 0; i < sizes.size(); ++i) {
      double c0 = thread_cpu_s();
      sizes[i].model = hil::model::assemble_model(sizes[i].building);
      a[i].push_back(1e3 * (thread_cpu_s() - c0));
      c0 = thread_cpu_s();
      (void)hil::model::modal_analysis(sizes[i].model);
      m[i].push_back(1e3 * (thread_cpu_s() - c0));
    }
  }
  for (size_t i = 0; i < sizes.size(); ++i) asm_ms.value[i] = median(a[i]), modal_ms.value[i] = median(m[i]);
}

void measure_plant(Bench& bench, std::vector<Size>& sizes, const Settings& s) {
  Figure& rtf = bench.figure("plant_rtf", "plant real-time factor per CPU s (1 kHz sensors, forces every 10 ms)", "x");
  Figure& setup = bench.figure("plant_setup_ms", "plant integrator set-up", "ms");
  for (size_t i = 0; i < sizes.size(); ++i) {
    if (auto why = bench.skip_reason(rtf.cost_s, i); !why.empty()) {
      rtf.note[i] = setup.note[i] = why;
      continue;
    }
    const auto& model = sizes[i].model;
    std::vector<double> f, st;
    const auto t_all = Clock::now();
    for (int r = 0; r < s.reps && (r == 0 || seconds_since(t_all) < s.rep_cap_s); ++r) {
      const double c0 = thread_cpu_s();
      hil::plant::PlantIntegrator integrator(model, hil::plant::IntegratorOptions{});
      st.push_back(1e3 * (thread_cpu_s() - c0));
      hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, 1);
      hil::plant::PlantConfig config;
      config.control_rate_hz = 100.0;
      config.sensor_rate_hz = 1000.0;
      config.duration_s = s.plant_duration_s;
      hil::plant::PlantLoop loop(model, integrator, sensors, config);
      InstantResponder io(model, loop.control_period_ns());
      const double c1 = thread_cpu_s();
      const auto summary = loop.run(io);
      f.push_back(summary.simulated_s / (thread_cpu_s() - c1));  // simulated s per CPU s
    }
    rtf.cost_s[i] = seconds_since(t_all) / static_cast<double>(f.size());
    rtf.value[i] = median(f);
    setup.value[i] = median(st);
  }
}

void measure_mhe(Bench& bench, std::vector<Size>& sizes, const Settings& s) {
  Figure& med = bench.figure("mhe_median_ms", "MHE step, median (default order)", "ms");
  Figure& p99 = bench.figure("mhe_p99_ms", "MHE step, p99", "ms");
  Figure& setup = bench.figure("mhe_setup_ms", "MHE estimation model set-up", "ms");
  for (size_t i = 0; i < sizes.size(); ++i) {
    if (auto why = bench.skip_reason(med.cost_s, i); !why.empty()) {
      med.note[i] = p99.note[i] = setup.note[i] = why;
      continue;
    }
    const auto& model = sizes[i].model;
    const auto t_all = Clock::now();
    const hil::estimator::EstimationModelOptions eo;  // the library's defaults
    const double c0 = thread_cpu_s();
    const auto em = hil::estimator::make_estimation_model(model, eo);
    setup.value[i] = 1e3 * (thread_cpu_s() - c0);
    hil::estimator::SimulationOptions so;
    so.seed = 100;
    so.duration_s = s.mhe_duration_s;
    so.sample_period_s = eo.sample_period_s;
    const auto run = hil::estimator::simulate_sensors(model, model.x0, so);
    hil::estimator::MovingHorizonEstimator mhe(em, hil::estimator::MheOptions{});
    std::vector<double> ms;
    for (size_t k = 0; k < run.frames.size(); ++k) {
      mhe.add_frame(run.frames[k]);
      if (k % 10 != 0) continue;
      const double c0 = thread_cpu_s();
      (void)mhe.estimate();
      if (k >= 20) ms.push_back(1e3 * (thread_cpu_s() - c0));  // not the first two: the window's start-up (the problem is built)
    }
    med.value[i] = median(ms);
    p99.value[i] = quantile(ms, 0.99);
    med.cost_s[i] = seconds_since(t_all);
  }
}

void measure_mpc(Bench& bench, std::vector<Size>& sizes, const Settings& s) {
  Figure& prep = bench.figure("mpc_prepare_s", "MPC preparation (MpcController)", "s");
  Figure& cold = bench.figure("mpc_cold_ms", "MPC cold step (first, from x0)", "ms");
  Figure& warm = bench.figure("mpc_warm_median_ms", "MPC warm step, median", "ms");
  Figure& warm99 = bench.figure("mpc_warm_p99_ms", "MPC warm step, p99", "ms");
  Figure& gpcg = bench.figure("mpc_warm_gpcg_median_ms", "MPC warm step, median, GPCG only (one method at every size)", "ms");
  for (size_t i = 0; i < sizes.size(); ++i) {
    if (auto why = bench.skip_reason(warm.cost_s, i); !why.empty()) {
      prep.note[i] = cold.note[i] = warm.note[i] = warm99.note[i] = gpcg.note[i] = why;
      continue;
    }
    const auto& model = sizes[i].model;
    const auto t_all = Clock::now();
    hil::mpc::MpcConfig cfg;  // the mpc process's defaults (mpc/mpc_main.cpp): 100 Hz, 0.5 s, pH cost ...
    cfg.control_period_s = 0.01;
    cfg.horizon_steps = 50;
    cfg.solve_budget_s = 1.0;  // ... but no budget cut: the step's full cost
    const auto plant = hil::model::discretise_midpoint(model, cfg.control_period_s);
    std::vector<double> prep_s, cold_ms, warm_ms;
    int not_converged = 0;
    for (int r = 0; r < s.reps && (r == 0 || seconds_since(t_all) < s.rep_cap_s); ++r) {
      double c0 = thread_cpu_s();
      hil::mpc::MpcController mpc(model, cfg);
      prep_s.push_back(thread_cpu_s() - c0);
      Eigen::VectorXd x = model.x0;
      const int steps = static_cast<int>(std::lround(s.mpc_duration_s / cfg.control_period_s));
      for (int k = 0; k < steps; ++k) {
        c0 = thread_cpu_s();
        const auto step = mpc.step(x);
        (k == 0 ? cold_ms : warm_ms).push_back(1e3 * (thread_cpu_s() - c0));
        not_converged += !step.solution.converged;
        x = plant.step(x, step.force_N);
      }
    }
    // The same closed loop with the solver's explicit form switched off (use_explicit_form = false): GPCG at every
    // size, so that its growth is one method's (the default switches method at m N > explicit_max_variables).
    {
      hil::mpc::MpcConfig c = cfg;
      c.solver.use_explicit_form = false;
      hil::mpc::MpcController mpc(model, c);
      Eigen::VectorXd x = model.x0;
      std::vector<double> ms;
      const int steps = static_cast<int>(std::lround(s.mpc_duration_s / cfg.control_period_s));
      for (int k = 0; k < steps; ++k) {
        const double c0 = thread_cpu_s();
        const auto step = mpc.step(x);
        if (k > 0) ms.push_back(1e3 * (thread_cpu_s() - c0));
        x = plant.step(x, step.force_N);
      }
      gpcg.value[i] = median(ms);
    }
    prep.value[i] = median(prep_s);
    cold.value[i] = median(cold_ms);
    warm.value[i] = median(warm_ms);
    warm99.value[i] = quantile(warm_ms, 0.99);
    warm.cost_s[i] = seconds_since(t_all) / static_cast<double>(prep_s.size());
    const int mN = model.n_inputs() * cfg.horizon_steps;
    const bool explicit_form = mN <= hil::mpc::OcpSpec{}.explicit_max_variables;
    char b[200];
    std::snprintf(b, sizeof b, "m N = %d: %s; %d of %zu steps not converged", mN,
                  explicit_form ? "explicit form + active set" : "GPCG (m N > explicit_max_variables)", not_converged,
                  cold_ms.size() + warm_ms.size());
    warm.note[i] = b;
  }
}

void measure_ocp(Bench& bench, std::vector<Size>& sizes, const Settings& s) {
  Figure& prep = bench.figure("ocp_prepare_s", "OCP T = 1 s preparation (ModalOcp)", "s");
  Figure& solve = bench.figure("ocp_solve_s", "OCP T = 1 s solve (N = 300, KKT 1e-9)", "s");
  for (size_t i = 0; i < sizes.size(); ++i) {
    if (auto why = bench.skip_reason(solve.cost_s, i); !why.empty()) {
      prep.note[i] = solve.note[i] = why;
      continue;
    }
    const auto& model = sizes[i].model;
    const auto t_all = Clock::now();
    hil::mpc::OcpSpec spec;  // the paper's problem (the library's other defaults)
    spec.h_s = 1.0 / 300.0;
    spec.n_steps = 300;
    spec.weight = hil::mpc::StateWeight::hamiltonian();
    spec.cost = hil::mpc::ControlCost::kSuppliedEnergy;
    const double c0 = thread_cpu_s();
    const hil::mpc::ModalOcp ocp(model, spec);
    prep.value[i] = thread_cpu_s() - c0;
    const hil::mpc::OcpSolver solver(ocp);
    std::vector<double> t;
    hil::mpc::OcpSolution sol;
    for (int r = 0; r < s.reps && (r == 0 || seconds_since(t_all) < s.rep_cap_s); ++r) {
      sol = solver.solve(model.x0);
      t.push_back(sol.solve_cpu_s);
    }
    solve.value[i] = median(t);
    solve.cost_s[i] = prep.value[i] + solve.value[i];
    char b[200];
    std::snprintf(b, sizeof b, "%d variables, %s, %d sweeps, %d active bounds", ocp.n_variables(),
                  sol.converged ? "converged" : sol.status.c_str(), sol.hessian_products, sol.active_bounds);
    solve.note[i] = b;
  }
}

std::string cell(double v) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, std::abs(v) >= 100 ? "%.0f" : std::abs(v) >= 10 ? "%.1f" : std::abs(v) >= 1 ? "%.2f" : "%.3g", v);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_scaling: assembly, plant, MHE, MPC and OCP costs over building size (docs/scaling.md)"};
  const char* src = std::getenv("HIL_SOURCE_DIR");
  const std::string dir = std::string(src ? src : ".") + "/deploy/buildings/";
  std::vector<std::string> buildings{dir + "paper-6storey.toml", dir + "tower-12.toml", dir + "tower-24.toml",
                                     dir + "tower-48.toml"};
  Settings s;
  double budget_s = 150.0;
  std::string json_path;
  std::set<std::string> skip;
  app.add_option("--building", buildings, "building files, smallest (the baseline) first")->check(CLI::ExistingFile)->capture_default_str();
  app.add_option("--reps", s.reps, "repetitions (cheap figures always; the others while within --rep-cap-s)")->capture_default_str();
  app.add_option("--rep-cap-s", s.rep_cap_s, "repeat an expensive measurement only while its total is below this")->capture_default_str();
  app.add_option("--budget-s", budget_s, "do not run a measurement extrapolated to take longer than this")->capture_default_str();
  app.add_option("--plant-duration-s", s.plant_duration_s, "simulated seconds per plant run")->capture_default_str();
  app.add_option("--mhe-duration-s", s.mhe_duration_s, "simulated seconds of sensor frames per MHE run")->capture_default_str();
  app.add_option("--mpc-duration-s", s.mpc_duration_s, "closed-loop seconds per MPC run")->capture_default_str();
  app.add_option("--skip", skip, "leave out: plant, mhe, mpc, ocp")->check(CLI::IsMember({"plant", "mhe", "mpc", "ocp"}));
  app.add_option("--json", json_path, "also write the JSON object to this file");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  spdlog::set_level(spdlog::level::warn);
  // One allocator state for every size: glibc's dynamic mmap threshold would otherwise rise after the largest
  // model's matrices are freed, and the smaller sizes' matrices then come from already-touched heap memory
  // while the first size's did not (the paper tower's assembly: 2 ms against 18 ms with page faults). Fixed
  // thresholds, no trimming: every size works on warm memory (arrays above 32 MiB, only the 48-storey J, R, Q,
  // are still mapped fresh). A fresh process's first assembly pays the page faults on top (bench_model).
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);

  const auto t_start = Clock::now();
  std::vector<Size> sizes;
  try {
    for (const auto& p : buildings) {
      Size z;
      z.path = p;
      z.building = hil::model::parse_building_file(p);
      z.storeys = storeys_of(z.building);
      sizes.push_back(std::move(z));
    }
  } catch (const hil::InputError& e) {
    std::fprintf(stderr, "bench_scaling: %s\n", e.what());
    return 2;
  }
  Bench bench(sizes, budget_s);
  auto stage = [&](const char* name) {
    std::fprintf(stderr, "bench_scaling: %s (%.0f s)\n", name, seconds_since(t_start));
  };
  stage("assembly and modal analysis");
  measure_model(bench, sizes, s);
  if (!skip.count("plant")) stage("plant"), measure_plant(bench, sizes, s);
  if (!skip.count("mhe")) stage("mhe"), measure_mhe(bench, sizes, s);
  if (!skip.count("mpc")) stage("mpc"), measure_mpc(bench, sizes, s);
  if (!skip.count("ocp")) stage("ocp"), measure_ocp(bench, sizes, s);
  const double total_s = seconds_since(t_start);

  std::vector<double> x;
  for (const auto& z : sizes) x.push_back(z.storeys);
  std::printf("bench_scaling: %zu buildings in one run, %.0f s wall (%.0f %% of it on this thread's CPU); medians of thread "
              "CPU time; (xR) = ratio to the first building\n",
              sizes.size(), total_s, 100.0 * thread_cpu_s() / total_s);
  std::printf("%-60s", "building: storeys / states / actuators / sensors");
  for (const auto& z : sizes)
    std::printf("  %d/%d/%d/%d", z.storeys, z.model.n_state(), z.model.n_inputs(), z.model.n_sensors());
  std::printf("\n");
  hil::Json j;
  j["bench"] = "scaling";
  j["seconds"] = hil::json::rounded(total_s, 1);
  j["cpu_share"] = hil::json::rounded(thread_cpu_s() / total_s, 3);
  j["sizes"] = hil::Json::array();
  for (const auto& z : sizes) {
    hil::Json e;
    e["building"] = z.model.name;
    e["storeys"] = z.storeys;
    e["n_dof"] = z.model.n_dof();
    e["n_state"] = z.model.n_state();
    e["n_inputs"] = z.model.n_inputs();
    e["n_sensors"] = z.model.n_sensors();
    j["sizes"].push_back(e);
  }
  j["figures"] = hil::Json::array();
  for (const auto& f : bench.figures()) {
    const auto fit = loglog_fit(x, f.value);
    std::printf("%-60s", (f.label + " [" + f.unit + "]").c_str());
    for (size_t i = 0; i < sizes.size(); ++i) {
      const double ratio = f.value[i] / f.value[0];
      std::printf("  %s", cell(f.value[i]).c_str());
      if (i > 0 && std::isfinite(ratio)) std::printf(" (x%s)", cell(ratio).c_str());
    }
    if (fit) std::printf("  exponent %.2f", fit->first);
    std::printf("\n");
    for (size_t i = 0; i < sizes.size(); ++i)
      if (!f.note[i].empty()) std::printf("    %d storeys: %s\n", sizes[i].storeys, f.note[i].c_str());
    hil::Json e;
    e["key"] = f.key;
    e["label"] = f.label;
    e["unit"] = f.unit;
    e["values"] = hil::Json::array();
    e["ratios"] = hil::Json::array();
    e["notes"] = hil::Json::array();
    for (size_t i = 0; i < sizes.size(); ++i) {
      e["values"].push_back(std::isfinite(f.value[i]) ? hil::Json(hil::json::significant(f.value[i], 5)) : hil::Json());
      const double ratio = f.value[i] / f.value[0];
      e["ratios"].push_back(std::isfinite(ratio) ? hil::Json(hil::json::significant(ratio, 4)) : hil::Json());
      e["notes"].push_back(f.note[i]);
    }
    e["exponent"] = fit ? hil::Json(hil::json::rounded(fit->first, 3)) : hil::Json();
    j["figures"].push_back(e);
  }
  const std::string line = hil::json::dump(j);
  std::printf("%s\n", line.c_str());
  if (!json_path.empty()) {
    std::ofstream out(json_path);
    out << line << "\n";
    if (!out) {
      std::fprintf(stderr, "bench_scaling: cannot write %s\n", json_path.c_str());
      return 1;
    }
  }
  return 0;
}
