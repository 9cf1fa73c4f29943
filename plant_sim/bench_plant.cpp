// bench_plant: real-time factor (simulated s per wall s) of the full paper tower (304 states) in lockstep at a
// 1 kHz sensor rate against an INSTANT responder, IN PROCESS: PlantLoop with a PlantIo whose "peer" answers
// each control tick's frame at once (force_i = clamp(-gain * reading_i) on the collocated stroke sensors, so
// the forces change every tick and the integrator restarts every tick: the worst case for a BDF method).
// No DDS: this measures the simulator (integration, sensors, noise, truth incl. the 304-vector x), not the
// network. Several repetitions; medians are reported. The last line is one JSON object.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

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

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Case {
  double control_hz;
  double sensor_hz;
  double gain;
  hil::plant::Method method;
};

}  // namespace

int main(int argc, char** argv) {
  spdlog::set_level(spdlog::level::warn);
  const std::string building = argc > 1 ? argv[1] : "deploy/buildings/paper-6storey.toml";
  const int kRepetitions = argc > 4 ? std::stoi(argv[4]) : 5;  // usage: bench_plant [building] [rtol] [atol fraction] [repetitions]
  constexpr double kDurationS = 1.0;      // the paper's horizon
  constexpr double kGainNPerM = 2e7;      // collocated stroke feedback: forces of some 10 kN, changing every tick
  const auto model = hil::model::load_model(building);
  using hil::plant::Method;
  const std::vector<Case> cases = {{100.0, 1000.0, kGainNPerM, Method::kCvodes},
                                   {1000.0, 1000.0, kGainNPerM, Method::kCvodes},
                                   {100.0, 1000.0, 0.0, Method::kCvodes},
                                   {100.0, 1000.0, kGainNPerM, Method::kModalExact},
                                   {1000.0, 1000.0, kGainNPerM, Method::kModalExact}};
  std::vector<double> rtf_median(cases.size()), steps(cases.size()), residual(cases.size());
  for (size_t c = 0; c < cases.size(); ++c) {
    std::vector<double> rtf;
    for (int r = 0; r < kRepetitions; ++r) {
      hil::plant::IntegratorOptions options;
      if (argc > 2) options.relative_tolerance = std::stod(argv[2]);
      if (argc > 3) options.absolute_tolerance_fraction = std::stod(argv[3]);
      options.method = cases[c].method;
      hil::plant::PlantIntegrator integrator(model, options);
      hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, 1);
      hil::plant::PlantConfig config;
      config.control_rate_hz = cases[c].control_hz;
      config.sensor_rate_hz = cases[c].sensor_hz;
      config.duration_s = kDurationS;
      hil::plant::PlantLoop loop(model, integrator, sensors, config);
      InstantIo io(model, loop.control_period_ns(), cases[c].gain);
      const auto summary = loop.run(io);
      rtf.push_back(summary.real_time_factor);
      steps[c] = static_cast<double>(summary.integrator.steps);
      residual[c] = summary.energy_residual_J / summary.initial_J;
    }
    rtf_median[c] = median(rtf);
    std::printf("%-11s control %6.0f Hz, sensors %6.0f Hz, gain %.0e N/m: real-time factor median %.2f (min %.2f, max %.2f) "
                "over %d runs of %.1f s; %g steps; energy residual %.2e of H0\n",
                hil::plant::method_name(cases[c].method), cases[c].control_hz, cases[c].sensor_hz, cases[c].gain,
                rtf_median[c],
                *std::min_element(rtf.begin(), rtf.end()), *std::max_element(rtf.begin(), rtf.end()), kRepetitions,
                kDurationS, steps[c], residual[c]);
  }
  std::printf("{\"bench\":\"plant\",\"model\":\"%s\",\"n_state\":%d,\"sensor_rate_hz\":1000,\"control_rate_hz\":100,"
              "\"in_process\":true,\"repetitions\":%d,\"real_time_factor\":%.3f,"
              "\"real_time_factor_control_1khz\":%.3f,\"real_time_factor_uncontrolled\":%.3f,"
              "\"real_time_factor_exact\":%.3f,\"real_time_factor_exact_control_1khz\":%.3f,"
              "\"energy_residual_rel\":%.3e,\"integrator\":\"cvodes\"}\n",
              model.name.c_str(), model.n_state(), kRepetitions, rtf_median[0], rtf_median[1], rtf_median[2],
              rtf_median[3], rtf_median[4], residual[0]);
  return 0;
}
