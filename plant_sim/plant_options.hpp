#pragma once
// The plant_sim process's command line and its translation into PlantConfig and IntegratorOptions
// (plant_sim/plant_sim_main.cpp adds the process options of idl/process_startup.hpp to it): every option and its
// default in one place, the load options of plant_sim/load_options.hpp among them, so that
// tests/plant_sim/plant_options_test.cpp parses the same options the process does and checks the translation
// without DDS. Library hil_plant_options; docs/plant_sim.md "CLI" lists the options.
#include <cstdint>
#include <string>

#include <CLI/CLI.hpp>

#include "plant_sim/integrator.hpp"
#include "plant_sim/load_options.hpp"
#include "plant_sim/plant_loop.hpp"

namespace hil::plant {

struct PlantOptions {
  // The main sets default_building(argv[0]) before add_plant_options (the default shown in --help).
  std::string building = "deploy/buildings/paper-6storey.toml";
  uint64_t seed = 1;                   // sensor noise, faults, gusts, wind field, ground motion
  std::string mode = "lockstep";       // lockstep | realtime
  std::string realtime_start = "first-input";  // first-input | immediate (PlantConfig::realtime_start)
  std::string force_update = "auto";   // auto | tick | frame (PlantConfig::force_update; auto: frame for real time with CAN)
  std::string actuators = "ideal";     // ideal | can
  std::string coordinates = "auto";    // auto | modal | physical
  std::string method = "cvodes";       // --integrator cvodes | arkode | exact
  double lockstep_timeout_ms = 2000;
  // actuators/state from several gateways: how long a tick waits for the missing ones after the first part
  // (0: half the lockstep timeout); docs/actuator_gw.md, "Several gateways".
  double gateway_timeout_s = 0.0;
  double resend_ms = 200;
  double rtol = 3e-8;
  double atol_fraction = 3e-9;
  double late_warning_ms = PlantConfig{}.late_warning_s * 1e3;
  bool legacy_cvodes = false;
  bool json = false;
  // --duration-s, --control-rate-hz, --sensor-rate-hz, --limit-tolerance, --progress-s; the other fields come
  // from the options above (make_plant_config).
  PlantConfig config;
  PlantPeers peers;                    // --startup-timeout-s, --wait-sensor-readers, --wait-truth-readers, --wait-fault-writers
  LoadOptions loads;                   // add_load_options (plant_sim/load_options.hpp)
};

// deploy/buildings/paper-6storey.toml of the project root when the executable is build/bin/<exe> in it and
// the file is there (absolute, normalised), else the relative path.
std::string default_building(const char* argv0);

// Adds the options to `app`, writing into `options` (which must outlive the parse), in the order of the
// process's --help.
void add_plant_options(CLI::App& app, PlantOptions& options);

// options.config with the seed, the mode, the actuator source, the lockstep timeout, the first tick's timeout
// (= --startup-timeout-s), the resend interval and the late warning, in s.
PlantConfig make_plant_config(const PlantOptions& options);

// The tolerances, the method, the coordinates; --legacy-cvodes: no output interpolation, no fast kernels.
IntegratorOptions make_integrator_options(const PlantOptions& options);

}  // namespace hil::plant
