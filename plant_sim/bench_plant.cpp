// bench_plant: real-time factor (simulated s per wall s) of the full paper tower (304 states) in lockstep at a
// 1 kHz sensor rate against an INSTANT responder, IN PROCESS: PlantLoop with a PlantIo whose "peer" answers
// each control tick's frame at once (force_i = clamp(-gain * reading_i) on the collocated stroke sensors, so
// the forces change every tick and the integrator restarts every tick: the worst case for a BDF method).
// No DDS: this measures the simulator (integration, sensors, noise, truth incl. the 304-vector x), not the
// network. Several repetitions; medians are reported. The last line is one JSON object.
// The profile (last): the fast case's calls as PlantLoop makes them, each phase timed on the thread's CPU clock:
// integrator (set_forces, advance_to), sensor output (C x), sensor noise (SensorModel::sample into a SensorFrame),
// frame CDR (serialising the SensorFrame as the DDS writer does), truth state (state() into a PlantTruth), truth
// CDR; CPU s per simulated s, medians over the repetitions.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <stdexcept>
#include <string>
#include <vector>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <spdlog/spdlog.h>

#include "idl/json.hpp"
#include "model/building.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/plant_loop.hpp"
#include "plant_sim/sensors.hpp"

namespace {

class InstantIo final : public hil::plant::PlantIo {
 public:
  InstantIo(const hil::model::PhModel& model, uint64_t period_ns, double gain_N_per_m)
      : model_(model), period_ns_(period_ns), gain_(gain_N_per_m) {}
  void publish_sensors(const hil::msg::SensorFrame& f) override {
    if (f.stamp_ns() % period_ns_ != 0) return;
    hil::plant::ForceInput in;
    in.stamp_ns = f.stamp_ns();
    in.seq = f.seq();
    in.force_N.resize(model_.n_inputs());
    for (int i = 0; i < model_.n_inputs(); ++i) {
      const double v = f.values().empty() ? 0.0 : f.values()[i % f.values().size()];
      in.force_N[i] = std::clamp(-gain_ * v, -model_.u_max[i], model_.u_max[i]);
    }
    queue_.push_back(std::move(in));
  }
  void publish_truth(const hil::msg::PlantTruth& t) override { last_h_ = t.hamiltonian_J(); }
  void publish_health(const hil::msg::HealthEvent&) override {}
  bool next_force_input(hil::plant::ForceInput& in, std::chrono::nanoseconds) override {
    if (queue_.empty()) return false;
    in = std::move(queue_.front());
    queue_.pop_front();
    return true;
  }
  bool next_fault(hil::msg::FaultCommand&) override { return false; }

 private:
  const hil::model::PhModel& model_;
  uint64_t period_ns_;
  double gain_;
  std::deque<hil::plant::ForceInput> queue_;
  double last_h_ = 0.0;
};

double thread_cpu_s();

// The profile of one run of the fast case (see the header): CPU s per simulated s of each phase.
struct Profile {
  double integrator = 0, output = 0, noise = 0, frame_cdr = 0, state = 0, truth_cdr = 0;
};

Profile profile_run(const hil::model::PhModel& model, const hil::plant::IntegratorOptions& options, double gain,
                    double duration_s) {
  hil::plant::PlantIntegrator integrator(model, options);
  hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, 1);
  const int out = model.n_sensors() > 0 ? integrator.prepare_output(model.C) : -1;
  std::vector<char> buffer(1 << 22);
  Profile p;
  Eigen::VectorXd u = Eigen::VectorXd::Zero(model.n_inputs()), y, x;
  const int ticks = static_cast<int>(std::lround(duration_s * 100.0));
  for (int k = 0; k < ticks; ++k) {
    double t0 = thread_cpu_s();
    integrator.set_forces(u);
    integrator.hold_forces_until(0.01 * (k + 1));
    p.integrator += thread_cpu_s() - t0;
    hil::msg::SensorFrame frame;
    for (int j = 1; j <= 10; ++j) {
      t0 = thread_cpu_s();
      integrator.advance_to(0.01 * k + 0.001 * j);
      const double t1 = thread_cpu_s();
      if (out >= 0) integrator.output(out, y);
      const double t2 = thread_cpu_s();
      std::vector<double> values;
      std::vector<bool> valid;
      if (out >= 0) sensors.sample(0.01 * k + 0.001 * j, y, values, valid);
      frame.values(std::move(values));
      frame.valid(std::move(valid));
      const double t3 = thread_cpu_s();
      eprosima::fastcdr::FastBuffer fb(buffer.data(), buffer.size());
      eprosima::fastcdr::Cdr cdr(fb);
      frame.serialize(cdr);
      const double t4 = thread_cpu_s();
      p.integrator += t1 - t0;
      p.output += t2 - t1;
      p.noise += t3 - t2;
      p.frame_cdr += t4 - t3;
    }
    t0 = thread_cpu_s();
    hil::msg::PlantTruth truth;
    integrator.state(x);
    truth.x(std::vector<double>(x.data(), x.data() + x.size()));
    truth.hamiltonian_J(integrator.hamiltonian_J());
    const double t1 = thread_cpu_s();
    eprosima::fastcdr::FastBuffer fb(buffer.data(), buffer.size());
    eprosima::fastcdr::Cdr cdr(fb);
    truth.serialize(cdr);
    p.state += t1 - t0;
    p.truth_cdr += thread_cpu_s() - t1;
    const auto& v = frame.values();
    for (int i = 0; i < model.n_inputs(); ++i) {  // the instant responder's feedback
      const double r = v.empty() ? 0.0 : v[i % v.size()];
      u[i] = std::clamp(-gain * r, -model.u_max[i], model.u_max[i]);
    }
  }
  for (double* f : {&p.integrator, &p.output, &p.noise, &p.frame_cdr, &p.state, &p.truth_cdr}) *f /= duration_s;
  return p;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// One integrator configuration as the bench names it.
struct Config {
  std::string name;
  hil::plant::IntegratorOptions options;
};

struct Case {
  std::string key;  // JSON key prefix
  double control_hz;
  double gain;
  const Config* config;
};

struct Result {
  std::vector<double> rtf, cpu_rtf;
  long steps = 0, rhs = 0, setups = 0, nonlinear = 0, error_fails = 0, restarts = 0;
  double residual = 0.0;
};

}  // namespace

int run(int argc, char** argv);

constexpr const char* kUsage =
    "usage: bench_plant [BUILDING [RTOL [ATOL_FRACTION [REPETITIONS]]]]  (rtol/atol apply to the fast "
    "configuration; default deploy/buildings/paper-6storey.toml, plant_sim's tolerances, 5 repetitions)";

int main(int argc, char** argv) {
  if (argc > 1 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    std::puts(kUsage);
    return 0;
  }
  try {
    return run(argc, argv);
  } catch (const std::logic_error&) {  // std::stod / std::stoi: invalid_argument, out_of_range
    std::fprintf(stderr, "bench_plant: RTOL, ATOL_FRACTION and REPETITIONS must be numbers\n%s\n", kUsage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_plant: %s\n%s\n", e.what(), kUsage);
    return 2;
  }
}

int run(int argc, char** argv) {
  spdlog::set_level(spdlog::level::warn);
  const std::string building = argc > 1 ? argv[1] : "deploy/buildings/paper-6storey.toml";
  const int kRepetitions = argc > 4 ? std::stoi(argv[4]) : 5;
  constexpr double kDurationS = 1.0;   // the paper's horizon
  constexpr double kSensorHz = 1000.0;
  constexpr double kGainNPerM = 2e7;   // collocated stroke feedback: forces of some 10 kN, changing every tick
  const auto model = hil::model::load_model(building);

  Config fast{"cvodes (default)", {}};
  if (argc > 2) fast.options.relative_tolerance = std::stod(argv[2]);
  if (argc > 3) fast.options.absolute_tolerance_fraction = std::stod(argv[3]);
  Config arkode{"arkode", fast.options};
  arkode.options.method = hil::plant::Method::kArkode;
  arkode.options.max_order = 5;
  // The configuration before issue 5's rework: CVODES stopping at every sensor sample, SUNDIALS' own (Debian:
  // unoptimised) serial vector and band solver, tolerances 1e-9 / 1e-10.
  Config baseline{"cvodes baseline", {}};
  baseline.options.relative_tolerance = 1e-9;
  baseline.options.absolute_tolerance_fraction = 1e-10;
  baseline.options.interpolate_outputs = false;
  baseline.options.fast_kernels = false;
  Config exact{"modal-exact", {}};
  exact.options.method = hil::plant::Method::kModalExact;

  const std::vector<Case> cases = {{"fast", 100.0, kGainNPerM, &fast},
                                   {"baseline", 100.0, kGainNPerM, &baseline},
                                   {"fast_control_1khz", 1000.0, kGainNPerM, &fast},
                                   {"fast_uncontrolled", 100.0, 0.0, &fast},
                                   {"arkode", 100.0, kGainNPerM, &arkode},
                                   {"exact", 100.0, kGainNPerM, &exact}};
  std::vector<Result> results(cases.size());
  std::vector<double> pair_ratio;
  // Repetitions interleaved over the cases, so that a change of the machine's load hits all of them alike.
  for (int r = 0; r < kRepetitions; ++r) {
    for (size_t c = 0; c < cases.size(); ++c) {
      hil::plant::PlantIntegrator integrator(model, cases[c].config->options);
      hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, 1);
      hil::plant::PlantConfig config;
      config.control_rate_hz = cases[c].control_hz;
      config.sensor_rate_hz = kSensorHz;
      config.duration_s = kDurationS;
      hil::plant::PlantLoop loop(model, integrator, sensors, config);
      InstantIo io(model, loop.control_period_ns(), cases[c].gain);
      const double cpu0 = thread_cpu_s();
      const auto summary = loop.run(io);
      const double cpu_s = thread_cpu_s() - cpu0;
      Result& res = results[c];
      res.rtf.push_back(summary.real_time_factor);
      res.cpu_rtf.push_back(cpu_s > 0 ? summary.simulated_s / cpu_s : 0.0);
      res.steps = summary.integrator.steps;
      res.rhs = summary.integrator.rhs_evaluations;
      res.setups = summary.integrator.linear_solver_setups;
      res.nonlinear = summary.integrator.nonlinear_iterations;
      res.error_fails = summary.integrator.error_test_failures;
      res.restarts = summary.integrator.restarts;
      res.residual = summary.energy_residual_J / summary.initial_J;
    }
    pair_ratio.push_back(results[0].rtf.back() / results[1].rtf.back());
  }
  // The profile of the fast case, repetitions of their own (after the cases: it does not change their figures).
  std::vector<Profile> profiles;
  for (int r = 0; r < kRepetitions; ++r) profiles.push_back(profile_run(model, fast.options, kGainNPerM, kDurationS));
  const auto profile_median = [&](double Profile::*f) {
    std::vector<double> v;
    for (const auto& p : profiles) v.push_back(p.*f);
    return median(v);
  };
  for (size_t c = 0; c < cases.size(); ++c) {
    const Result& res = results[c];
    std::printf("%-17s control %5.0f Hz, sensors %4.0f Hz, gain %.0e N/m: real-time factor median %7.2f (min %.2f, "
                "max %.2f; per CPU s %.2f) over %d runs of %.1f s; %ld steps, %ld rhs, %ld setups, %ld Newton, %ld "
                "error-test fails, %ld restarts; energy residual %.2e of H0\n",
                cases[c].config->name.c_str(), cases[c].control_hz, kSensorHz, cases[c].gain, median(res.rtf),
                *std::min_element(res.rtf.begin(), res.rtf.end()), *std::max_element(res.rtf.begin(), res.rtf.end()),
                median(res.cpu_rtf), kRepetitions, kDurationS, res.steps, res.rhs, res.setups, res.nonlinear,
                res.error_fails, res.restarts, res.residual);
  }
  const Profile prof{profile_median(&Profile::integrator), profile_median(&Profile::output),
                     profile_median(&Profile::noise),      profile_median(&Profile::frame_cdr),
                     profile_median(&Profile::state),      profile_median(&Profile::truth_cdr)};
  std::printf("profile (%s, control 100 Hz, sensors 1000 Hz, gain %.0e N/m), CPU s per simulated s, median of %d: "
              "integrator %.4f, sensor output %.4f, sensor noise %.4f, frame CDR %.4f, truth state %.4f, truth CDR "
              "%.4f; sum %.4f\n",
              fast.name.c_str(), kGainNPerM, kRepetitions, prof.integrator, prof.output, prof.noise, prof.frame_cdr,
              prof.state, prof.truth_cdr,
              prof.integrator + prof.output + prof.noise + prof.frame_cdr + prof.state + prof.truth_cdr);
  const double rtf = median(results[0].rtf), base = median(results[1].rtf);
  // The figures to the decimals (%.3e: 4 significant digits) printf gave them before (idl/json.hpp).
  using hil::json::rounded;
  using hil::json::significant;
  hil::Json j;
  j["bench"] = "plant";
  j["model"] = model.name;
  j["n_state"] = model.n_state();
  j["n_sensors"] = model.n_sensors();
  j["sensor_rate_hz"] = 1000;
  j["control_rate_hz"] = 100;
  j["in_process"] = true;
  j["repetitions"] = kRepetitions;
  j["integrator"] = "cvodes";
  j["rtol"] = significant(fast.options.relative_tolerance, 6);
  j["atol_fraction"] = significant(fast.options.absolute_tolerance_fraction, 6);
  j["real_time_factor"] = rounded(rtf, 3);
  j["baseline_real_time_factor"] = rounded(base, 3);
  j["ratio"] = rounded(base > 0 ? rtf / base : 0.0, 3);
  j["ratio_median_of_pairs"] = rounded(median(pair_ratio), 3);
  j["cpu_real_time_factor"] = rounded(median(results[0].cpu_rtf), 3);
  j["baseline_cpu_real_time_factor"] = rounded(median(results[1].cpu_rtf), 3);
  j["real_time_factor_control_1khz"] = rounded(median(results[2].rtf), 3);
  j["real_time_factor_uncontrolled"] = rounded(median(results[3].rtf), 3);
  j["real_time_factor_arkode"] = rounded(median(results[4].rtf), 3);
  j["real_time_factor_exact"] = rounded(median(results[5].rtf), 3);
  j["steps"] = results[0].steps;
  j["baseline_steps"] = results[1].steps;
  j["energy_residual_rel"] = significant(results[0].residual, 4);
  j["baseline_energy_residual_rel"] = significant(results[1].residual, 4);
  j["energy_residual_rel_control_1khz"] = significant(results[2].residual, 4);
  hil::Json pj;
  pj["integrator"] = significant(prof.integrator, 4);
  pj["sensor_output"] = significant(prof.output, 4);
  pj["sensor_noise"] = significant(prof.noise, 4);
  pj["frame_cdr"] = significant(prof.frame_cdr, 4);
  pj["truth_state"] = significant(prof.state, 4);
  pj["truth_cdr"] = significant(prof.truth_cdr, 4);
  j["profile_cpu_s_per_s"] = pj;
  std::printf("%s\n", hil::json::dump(j).c_str());
  return 0;
}
