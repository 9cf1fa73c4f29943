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
// --at-scale: instead of the table above, "the controller at scale" (docs/scaling.md): for each --at-scale-case
// (a building, a horizon and the explicit form's limit; default the paper tower at 0.5 s and 1 s, at 1 s also with
// the limit 2800, and the 24-storey tower at 0.5 s) and each --prediction-modes entry ("full", or r: the reduced
// prediction model with r modes and static correction, MpcConfig::prediction_modes; r-nostatic without), the
// MpcController at the mpc process's defaults (100 Hz, pH cost, W = Q, KKT 1e-6;
// a 1 s solve budget, so the step's whole cost is measured) in closed loop from x0 against the FULL midpoint plant
// (as bench_mpc) for --at-scale-duration-s: preparation, cold step, warm step median and p99 (thread CPU time),
// the energy withdrawn from the plant (-sum of the supplied energy h u^T y_{k+1/2} of the full model) and its loss
// against full order in the same case.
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
// The run's JSON as the last line of stdout and, with --json, into that file; the exit code.
int emit_json(const hil::Json& j, const std::string& json_path) {
  const std::string line = hil::json::dump(j);
  std::printf("%s\n", line.c_str());
  if (json_path.empty()) return 0;
  std::ofstream out(json_path);
  out << line << "\n";
  if (out) return 0;
  std::fprintf(stderr, "bench_scaling: cannot write %s\n", json_path.c_str());
  return 1;
}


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

struct AtScaleCase {
  std::string building, prediction;
  int storeys = 0, n_state = 0, n_inputs = 0, horizon_steps = 0, prediction_states = 0, eigenmodes = 0,
      static_shapes = 0, steps = 0, not_converged = 0;
  double horizon_s = 0, prepare_s = NAN, cold_ms = NAN, warm_median_ms = NAN, warm_p99_ms = NAN, warm_max_ms = NAN,
         withdrawn_J = NAN, loss_rel = NAN, final_energy_J = NAN, initial_energy_J = NAN, median_sweeps = NAN;
  bool explicit_form = false;
  int explicit_max = 0;
};

// One --at-scale-case: a building, a horizon and the explicit form's limit (-1: the default).
struct AtScaleSpec {
  size_t building = 0;  // index into the sizes
  double horizon_s = 0.5;
  int explicit_max = -1;
};

std::vector<AtScaleCase> measure_at_scale(const std::vector<Size>& sizes, const std::vector<AtScaleSpec>& specs,
                                          const std::vector<std::string>& predictions, double duration_s) {
  std::vector<AtScaleCase> out;
  for (const auto& spec : specs) {
    const auto& z = sizes[spec.building];
    const auto& model = z.model;
    const double h = 0.01;
    const auto plant = hil::model::discretise_midpoint(model, h);  // the full plant
    const double horizon_s = spec.horizon_s;
    const int explicit_max = spec.explicit_max;
    {
      double full_withdrawn = NAN;
      for (const auto& pred : predictions) {
        AtScaleCase c;
        c.building = model.name;
        c.prediction = pred;
        c.storeys = z.storeys;
        c.n_state = model.n_state();
        c.n_inputs = model.n_inputs();
        c.horizon_s = horizon_s;
        hil::mpc::MpcConfig cfg;  // the mpc process's defaults: 100 Hz, pH cost, W = Q, KKT 1e-6 ...
        cfg.control_period_s = h;
        cfg.horizon_steps = std::max(1, static_cast<int>(std::lround(horizon_s / h)));
        cfg.solve_budget_s = 1.0;  // ... but no budget cut: the step's full cost
        cfg.prediction_modes = pred == "full" ? 0 : std::stoi(pred);
        cfg.prediction_static_correction = pred.find("-nostatic") == std::string::npos;
        if (explicit_max >= 0) cfg.explicit_max_variables = explicit_max;
        c.explicit_max = cfg.explicit_max_variables;
        c.horizon_steps = cfg.horizon_steps;
        std::fprintf(stderr, "bench_scaling: at scale: %s, horizon %.2f s, prediction %s\n", model.name.c_str(),
                     horizon_s, pred.c_str());
        double c0 = thread_cpu_s();
        hil::mpc::MpcController mpc(model, cfg);
        c.prepare_s = thread_cpu_s() - c0;
        c.prediction_states = mpc.n_prediction_state();
        c.eigenmodes = mpc.prediction_eigenmodes();
        c.static_shapes = mpc.prediction_static_shapes();
        c.explicit_form = mpc.ocp().has_explicit_form();
        Eigen::VectorXd x = model.x0;
        c.initial_energy_J = hil::model::hamiltonian(model, x);
        double withdrawn = 0.0;
        std::vector<double> warm, sweeps;
        c.steps = static_cast<int>(std::lround(duration_s / h));
        for (int k = 0; k < c.steps; ++k) {
          c0 = thread_cpu_s();
          const auto step = mpc.step(x);
          const double ms = 1e3 * (thread_cpu_s() - c0);
          if (k == 0)
            c.cold_ms = ms;
          else
            warm.push_back(ms), sweeps.push_back(step.solution.hessian_products);
          c.not_converged += !step.solution.converged;
          const Eigen::VectorXd x1 = plant.step(x, step.force_N);
          withdrawn -= hil::model::midpoint_step_energy(model, h, x, x1, step.force_N).supplied_J;
          x = x1;
        }
        c.withdrawn_J = withdrawn;
        c.final_energy_J = hil::model::hamiltonian(model, x);
        c.warm_median_ms = median(warm);
        c.warm_p99_ms = quantile(warm, 0.99);
        c.warm_max_ms = quantile(warm, 1.0);
        c.median_sweeps = median(sweeps);
        if (pred == "full") full_withdrawn = withdrawn;
        c.loss_rel = std::isfinite(full_withdrawn) ? 1.0 - withdrawn / full_withdrawn : NAN;
        out.push_back(c);
      }
    }
  }
  return out;
}

std::string cell(double v) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, std::abs(v) >= 100 ? "%.0f" : std::abs(v) >= 10 ? "%.1f" : std::abs(v) >= 1 ? "%.2f" : "%.3g", v);
  return b;
}

// The --at-scale run: its table (Markdown, as docs/scaling.md quotes it) and one JSON line.
int run_at_scale(const std::string& dir, const std::vector<std::string>& case_texts,
                 const std::vector<std::string>& predictions, double duration_s, const std::string& json_path) {
  const auto t_start = Clock::now();
  std::vector<Size> sizes;
  std::vector<AtScaleSpec> specs;
  try {
    for (const auto& text : case_texts) {
      // BUILDING[:HORIZON_S[:EXPLICIT_MAX]]; BUILDING a file, or a name in deploy/buildings/ without .toml.
      std::vector<std::string> f;
      size_t a = 0;
      for (size_t b; (b = text.find(':', a)) != std::string::npos; a = b + 1) f.push_back(text.substr(a, b - a));
      f.push_back(text.substr(a));
      if (f.size() > 3 || f[0].empty()) throw hil::InputError("--at-scale-case '" + text + "': BUILDING[:HORIZON_S[:EXPLICIT_MAX]]");
      AtScaleSpec spec;
      try {
        if (f.size() > 1) spec.horizon_s = std::stod(f[1]);
        if (f.size() > 2) spec.explicit_max = std::stoi(f[2]);
      } catch (const std::exception&) {
        throw hil::InputError("--at-scale-case '" + text + "': the horizon and the limit must be numbers");
      }
      if (!(spec.horizon_s >= 0.01 && spec.horizon_s <= 10.0) || spec.explicit_max < -1)
        throw hil::InputError("--at-scale-case '" + text + "': horizon 0.01..10 s, limit >= -1");
      const std::string path = f[0].find('/') != std::string::npos || f[0].ends_with(".toml") ? f[0] : dir + f[0] + ".toml";
      size_t i = 0;
      while (i < sizes.size() && sizes[i].path != path) ++i;
      if (i == sizes.size()) {
        Size z;
        z.path = path;
        z.building = hil::model::parse_building_file(path);
        z.storeys = storeys_of(z.building);
        z.model = hil::model::assemble_model(z.building);
        sizes.push_back(std::move(z));
      }
      spec.building = i;
      specs.push_back(spec);
    }
  } catch (const hil::InputError& e) {
    std::fprintf(stderr, "bench_scaling: %s\n", e.what());
    return 2;
  }
  const auto cases = measure_at_scale(sizes, specs, predictions, duration_s);
  const double total_s = seconds_since(t_start);
  std::printf("bench_scaling --at-scale: %zu cases in one run, %.0f s wall (%.0f %% of it on this thread's CPU); thread "
              "CPU time; closed loop %.2f s from x0 against the full midpoint plant; loss = 1 - withdrawn / withdrawn "
              "at full order\n",
              cases.size(), total_s, 100.0 * thread_cpu_s() / total_s, duration_s);
  std::printf("| building | horizon | solver | prediction model | states | preparation [s] | cold [ms] | warm median [ms] | "
              "warm p99 [ms] | withdrawn [J] | loss |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  hil::Json j;
  j["bench"] = "scaling_at_scale";
  j["seconds"] = hil::json::rounded(total_s, 1);
  j["cpu_share"] = hil::json::rounded(thread_cpu_s() / total_s, 3);
  j["duration_s"] = duration_s;
  j["cases"] = hil::Json::array();
  using hil::json::significant;
  for (const auto& c : cases) {
    char pred[96];
    if (c.prediction == "full")
      std::snprintf(pred, sizeof pred, "full (%d modes)", c.eigenmodes);
    else if (c.static_shapes > 0)
      std::snprintf(pred, sizeof pred, "%d modes + %d static", c.eigenmodes, c.static_shapes);
    else
      std::snprintf(pred, sizeof pred, "%d modes, no static correction", c.eigenmodes);
    char loss[32];
    if (c.prediction == "full" || !std::isfinite(c.loss_rel))
      std::snprintf(loss, sizeof loss, "-");
    else
      std::snprintf(loss, sizeof loss, "%.2g %%", 100.0 * c.loss_rel);
    char solver[64];
    std::snprintf(solver, sizeof solver, "%s (m N = %d%s)", c.explicit_form ? "explicit" : "GPCG",
                  c.horizon_steps * c.n_inputs, c.explicit_max != hil::mpc::OcpSpec{}.explicit_max_variables
                                                    ? (", limit " + std::to_string(c.explicit_max)).c_str() : "");
    std::printf("| %d storeys (%d states, %d act.) | %.2f s (N = %d) | %s | %s | %d | %s | %s | %s | %s | %.1f | %s |\n",
                c.storeys, c.n_state, c.n_inputs, c.horizon_s, c.horizon_steps, solver, pred, c.prediction_states,
                cell(c.prepare_s).c_str(), cell(c.cold_ms).c_str(), cell(c.warm_median_ms).c_str(),
                cell(c.warm_p99_ms).c_str(), c.withdrawn_J, loss);
    hil::Json e;
    e["building"] = c.building;
    e["storeys"] = c.storeys;
    e["n_state"] = c.n_state;
    e["n_inputs"] = c.n_inputs;
    e["horizon_s"] = c.horizon_s;
    e["horizon_steps"] = c.horizon_steps;
    e["variables"] = c.horizon_steps * c.n_inputs;
    e["explicit_form"] = c.explicit_form;
    e["explicit_max_variables"] = c.explicit_max;
    e["prediction"] = c.prediction;
    e["prediction_states"] = c.prediction_states;
    e["eigenmodes"] = c.eigenmodes;
    e["static_shapes"] = c.static_shapes;
    e["prepare_s"] = significant(c.prepare_s, 4);
    e["cold_ms"] = significant(c.cold_ms, 4);
    e["warm_median_ms"] = significant(c.warm_median_ms, 4);
    e["warm_p99_ms"] = significant(c.warm_p99_ms, 4);
    e["warm_max_ms"] = significant(c.warm_max_ms, 4);
    e["median_sweeps"] = c.median_sweeps;
    e["steps"] = c.steps;
    e["not_converged"] = c.not_converged;
    e["initial_energy_J"] = significant(c.initial_energy_J, 8);
    e["withdrawn_J"] = significant(c.withdrawn_J, 8);
    e["final_energy_J"] = significant(c.final_energy_J, 6);
    e["loss_rel"] = std::isfinite(c.loss_rel) ? hil::Json(significant(c.loss_rel, 4)) : hil::Json();
    j["cases"].push_back(e);
  }
  for (const auto& c : cases)
    std::printf("  %d storeys, %.2f s, limit %d, %s: m N = %d (%s), median %.0f sweeps per warm step, warm max %.3g ms, "
                "%d of %d steps not converged, H %.4g -> %.4g J\n",
                c.storeys, c.horizon_s, c.explicit_max, c.prediction.c_str(), c.horizon_steps * c.n_inputs,
                c.explicit_form ? "explicit form + active set" : "GPCG", c.median_sweeps, c.warm_max_ms,
                c.not_converged, c.steps, c.initial_energy_J, c.final_energy_J);
  return emit_json(j, json_path);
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
  bool at_scale = false;
  std::vector<std::string> at_scale_cases{"paper-6storey:0.5", "paper-6storey:1.0", "paper-6storey:1.0:2800",
                                          "tower-24:0.5"};
  std::vector<std::string> predictions{"full", "40", "20", "10"};
  double at_scale_duration_s = 3.0;
  app.add_flag("--at-scale", at_scale,
               "instead of the scaling table: the controller at scale (full against reduced prediction models)");
  app.add_option("--at-scale-case", at_scale_cases,
                 "with --at-scale: BUILDING[:HORIZON_S[:EXPLICIT_MAX]] (a file or a name in deploy/buildings/; horizon "
                 "default 0.5 s at 100 Hz; the explicit form's limit m N, default 2400)")->capture_default_str();
  app.add_option("--prediction-modes", predictions,
                 "with --at-scale: prediction models, 'full' (first: the loss's reference) or a mode count r (with "
                 "static correction) or r-nostatic (without)")
      ->check([](const std::string& v) -> std::string {
        if (v == "full") return "";
        try {
          size_t end = 0;
          const int r = std::stoi(v, &end);
          if (end != v.size() && v.substr(end) != "-nostatic") return "'full', r or r-nostatic";
          return r > 0 ? "" : "a mode count must be > 0";
        } catch (...) {
          return "'full' or a mode count";
        }
      })->capture_default_str();
  app.add_option("--at-scale-duration-s", at_scale_duration_s, "with --at-scale: closed-loop seconds per case")
      ->check(CLI::Range(0.02, 60.0))->capture_default_str();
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
  if (at_scale)
    return run_at_scale(dir, at_scale_cases, predictions, at_scale_duration_s, json_path);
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
  return emit_json(j, json_path);
}
