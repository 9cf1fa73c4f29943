#include "plant_sim/plant_options.hpp"

#include <filesystem>
#include <system_error>

namespace hil::plant {

std::string default_building(const char* argv0) {
  namespace fs = std::filesystem;
  const std::string rel = "deploy/buildings/paper-6storey.toml";
  std::error_code ec;
  const fs::path exe = fs::canonical(fs::path(argv0), ec);
  if (!ec) {
    const fs::path candidate = exe.parent_path() / ".." / ".." / rel;  // build/bin -> project root
    if (fs::exists(candidate)) return candidate.lexically_normal().string();
  }
  return rel;
}

void add_plant_options(CLI::App& app, PlantOptions& o) {
  PlantConfig& config = o.config;
  PlantPeers& peers = o.peers;
  app.add_option("--building", o.building, "building file (TOML)")->capture_default_str();
  app.add_option("--seed", o.seed, "seed of sensor noise, faults and gusts")->capture_default_str();
  app.add_option("--duration-s", config.duration_s, "simulated time in s")->capture_default_str();
  app.add_option("--control-rate-hz", config.control_rate_hz, "control ticks per s")->capture_default_str();
  app.add_option("--sensor-rate-hz", config.sensor_rate_hz, "sensor frames per s (integer multiple of the control rate)")
      ->capture_default_str();
  app.add_option("--mode", o.mode, "lockstep | realtime")->check(CLI::IsMember({"lockstep", "realtime"}))->capture_default_str();
  app.add_option("--realtime-start", o.realtime_start,
                 "real time: first-input (frame 0 goes out and the clock starts on the first force input that "
                 "carries a command, at most --startup-timeout-s later) | immediate (the clock starts when the peers "
                 "have matched)")
      ->check(CLI::IsMember({"first-input", "immediate"}))
      ->capture_default_str();
  app.add_option("--force-update", o.force_update,
                 "real time: when a force input acts: tick (from the next control tick) | frame (from the next sensor "
                 "frame after it arrived, as cylinders act) | auto (frame with --actuators can, else tick)")
      ->check(CLI::IsMember({"auto", "tick", "frame"}))
      ->capture_default_str();
  app.add_option("--actuators", o.actuators, "ideal (forces from mpc/command) | can (from actuators/state)")
      ->check(CLI::IsMember({"ideal", "can"}))->capture_default_str();
  app.add_option("--lockstep-timeout-ms", o.lockstep_timeout_ms, "lockstep: wait at most this for a tick's forces")
      ->capture_default_str();
  app.add_option("--gateway-timeout-s", o.gateway_timeout_s,
                 "--actuators can with several gateways (actuator_gw --interface): a tick waits at most this for the "
                 "missing gateways' state after the first one's, then applies 0 N to their cylinders and stops waiting "
                 "for them; in real time a cylinder no state carried for this long gets 0 N (0: half the lockstep "
                 "timeout)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--resend-ms", o.resend_ms, "lockstep: re-publish the tick's frame (same seq) this often while waiting")
      ->capture_default_str();
  app.add_option("--startup-timeout-s", peers.timeout_s,
                 "wait at most this for the peers to match before tick 0 (lockstep: exit 5 after; real time: start "
                 "anyway; 0 in real time: do not wait)")
      ->capture_default_str();
  app.add_option("--wait-sensor-readers", peers.sensor_readers,
                 "wait for this many plant/sensors readers (the estimator, hil-recorder)")
      ->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--wait-truth-readers", peers.truth_readers, "also wait for this many plant/truth readers")
      ->check(CLI::Range(0, 64))->capture_default_str();
  app.add_option("--wait-fault-writers", peers.fault_writers, "also wait for this many system/fault writers")
      ->capture_default_str();
  app.add_option("--wait-force-writers", peers.force_writers,
                 "wait for this many writers of the force input (several gateways, actuator_gw --interface: one "
                 "actuators/state writer each)")
      ->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--limit-tolerance", config.limit_tolerance, "accept |f| <= u_max (1 + this)")->capture_default_str();
  app.add_option("--rtol", o.rtol, "relative tolerance (CVODES, ARKODE)")->capture_default_str();
  app.add_option("--atol-fraction", o.atol_fraction, "absolute tolerance, as a fraction of the energy-norm amplitude (CVODES, ARKODE)")
      ->capture_default_str();
  app.add_option("--coordinates", o.coordinates, "auto | modal | physical (integrator coordinates)")
      ->check(CLI::IsMember({"auto", "modal", "physical"}))->capture_default_str();
  app.add_option("--integrator", o.method,
                 "cvodes (SUNDIALS CVODES BDF, the default) | arkode (SUNDIALS ARKODE ImEx ARK) | exact (modal "
                 "exponentials, not SUNDIALS)")
      ->check(CLI::IsMember({"cvodes", "arkode", "exact"}))->capture_default_str();
  app.add_flag("--legacy-cvodes", o.legacy_cvodes,
               "the configuration before the speed-up: stop at every sensor sample, SUNDIALS' own serial vector and "
               "band solver (pair with --rtol 1e-9 --atol-fraction 1e-10 for the old figures)");
  add_load_options(app, o.loads);  // --wind-csv, --gust*, --wind-field*, --ground*, --initial-state, --forces
  app.add_option("--late-warning-ms", o.late_warning_ms, "real time: a 5005 warning (at most one a second) above this lateness")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--progress-s", config.progress_every_s, "a progress line every this many simulated s (0: none)")
      ->capture_default_str();
  app.add_flag("--json", o.json, "print the run summary as one JSON object on the last line of stdout");
}

PlantConfig make_plant_config(const PlantOptions& o) {
  PlantConfig config = o.config;
  config.late_warning_s = o.late_warning_ms * 1e-3;
  config.seed = o.seed;
  config.mode = o.mode == "lockstep" ? TimeMode::kLockstep : TimeMode::kRealTime;
  config.actuators = o.actuators == "ideal" ? ActuatorSource::kIdeal : ActuatorSource::kCan;
  config.lockstep_timeout_s = o.lockstep_timeout_ms * 1e-3;
  config.first_tick_timeout_s = o.peers.timeout_s;
  config.resend_interval_s = o.resend_ms * 1e-3;
  config.realtime_start = o.realtime_start == "immediate" ? RealtimeStart::kImmediate : RealtimeStart::kFirstInput;
  const bool frame = o.force_update == "frame" || (o.force_update == "auto" && config.actuators == ActuatorSource::kCan);
  config.force_update = frame ? ForceUpdate::kFrame : ForceUpdate::kTick;
  return config;
}

IntegratorOptions make_integrator_options(const PlantOptions& o) {
  IntegratorOptions options;
  options.relative_tolerance = o.rtol;
  options.absolute_tolerance_fraction = o.atol_fraction;
  options.method = o.method == "exact"    ? Method::kModalExact
                   : o.method == "arkode" ? Method::kArkode
                                          : Method::kCvodes;
  if (o.legacy_cvodes) {
    options.interpolate_outputs = false;
    options.fast_kernels = false;
  }
  options.coordinates = o.coordinates == "modal"      ? Coordinates::kModal
                        : o.coordinates == "physical" ? Coordinates::kPhysical
                                                      : Coordinates::kAuto;
  return options;
}

}  // namespace hil::plant
