#pragma once
// plant_sim's options for the loads, the initial state and the force input (docs/plant_sim.md, "CLI",
// "Wind CSV", "Gust spectrum", "Continuous excitation"), declared on the process's CLI::App and turned into
// the ExternalLoads of plant_sim/loads.hpp and plant_sim/excitation.hpp. Library hil_plant_options, so that
// plant_sim_main.cpp stays wiring and the tests can parse the same options.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "model/ph_model.hpp"
#include "plant_sim/excitation.hpp"
#include "plant_sim/loads.hpp"
#include "plant_sim/plant_loop.hpp"

namespace hil::plant {

struct LoadOptions {
  std::string wind_csv;                  // --wind-csv
  bool gust = false;                     // --gust: one fully coherent Kaimal gust (unchanged since before)
  GustOptions gust_options;
  std::string gust_direction = "x";
  bool wind_field = false;               // --wind-field: Kaimal on every storey's facade, Davenport coherence
  WindFieldOptions wind_field_options;
  std::string wind_field_direction = "x";
  std::string ground = "none";           // --ground none | kanai-tajimi | clough-penzien | csv
  KanaiTajimiOptions ground_options;
  std::vector<double> ground_envelope_s; // --ground-envelope t1,t2,t3
  std::string ground_csv;                // --ground-csv (with --ground csv)
  std::string ground_direction = "x";
  std::string initial_state = "building";// --initial-state building | rest
  std::string forces = "input";          // --forces input | zero
};

// Declares every option above on `app` (the existing --wind-csv and --gust-* as they were).
void add_load_options(CLI::App& app, LoadOptions& options);

// The loads the options ask for, each with the seed (the gust takes it as it is, the wind field and the
// ground motion their own streams of it). Throws std::invalid_argument or std::runtime_error (CSV files) with
// the option or file at fault.
std::vector<std::shared_ptr<const ExternalLoad>> make_loads(const model::PhModel& model, const LoadOptions& options,
                                                            uint64_t seed);

// --forces zero: a PlantIo that keeps the inner port's force inputs (their stamps, so the lockstep handshake
// with the mpc stays as it is) but replaces their forces by zeros, so that no force acts on the structure: the
// uncontrolled run beside controlled ones with the same processes. A vector of the wrong length is still
// rejected (its length is kept); a NaN becomes a zero.
class ZeroForcesIo final : public PlantIo {
 public:
  explicit ZeroForcesIo(PlantIo& inner) : inner_(inner) {}
  void publish_sensors(const hil::msg::SensorFrame& frame) override { inner_.publish_sensors(frame); }
  void publish_truth(const hil::msg::PlantTruth& truth) override { inner_.publish_truth(truth); }
  void publish_health(const hil::msg::HealthEvent& event) override { inner_.publish_health(event); }
  bool next_force_input(ForceInput& input, std::chrono::nanoseconds timeout) override {
    if (!inner_.next_force_input(input, timeout)) return false;
    for (double& f : input.force_N) f = 0.0;
    return true;
  }
  bool next_fault(hil::msg::FaultCommand& command) override { return inner_.next_fault(command); }
  bool stop_requested() override { return inner_.stop_requested(); }
  bool command_seen() override { return inner_.command_seen(); }

 private:
  PlantIo& inner_;
};

}  // namespace hil::plant
