// plant_sim: the plant simulator process (docs/plant_sim.md). Options and wiring: the model, loads, integrator
// and sensors -> PlantLoop (plant_sim/plant_loop.hpp: the clock and the protocol), its topics PlantDdsIo
// (plant_sim/plant_dds_io.hpp), the start-up and end hil::dds::Process (idl/process_startup.hpp).
//
//   in:  mpc/command (ActuatorCommand, --actuators ideal) or actuators/state (ActuatorState, --actuators can);
//        system/fault (FaultCommand)
//   out: model/info (ModelInfo, transient local), plant/sensors (SensorFrame), plant/truth (PlantTruth),
//        system/health (HealthEvent)
// Logs go to stderr (SPDLOG_LEVEL honoured); with --json the last line of stdout is the run's summary as one
// JSON object. SIGINT or SIGTERM end the run at the next tick, with its summary, exit 0.
// Exit codes (idl/registry.hpp): 0 done (or stopped), 1 failure, 2 bad arguments or building file, 4 integrator
// failed, 5 peers never matched (lockstep start-up).
#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "model/building.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/load_options.hpp"
#include "plant_sim/model_identity.hpp"
#include "plant_sim/plant_dds_io.hpp"
#include "plant_sim/plant_loop.hpp"
#include "plant_sim/sensors.hpp"

namespace {
using namespace std::chrono_literals;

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

}  // namespace

int main(int argc, char** argv) {
  hil::init_logging("plant_sim");
  CLI::App app{"plant_sim: SUNDIALS simulation of the port-Hamiltonian building on DDS (lockstep or real time)"};
  std::string building = default_building(argv[0]);
  uint64_t seed = 1;
  hil::plant::PlantConfig config;
  std::string mode = "lockstep", actuators = "ideal", coordinates = "auto", method = "cvodes";
  double lockstep_timeout_ms = 2000, resend_ms = 200, rtol = 3e-8, atol_fraction = 3e-9;
  hil::plant::PlantPeers peers;
  bool json = false, legacy_cvodes = false;
  app.add_option("--building", building, "building file (TOML)")->capture_default_str();
  app.add_option("--seed", seed, "seed of sensor noise, faults and gusts")->capture_default_str();
  app.add_option("--duration-s", config.duration_s, "simulated time in s")->capture_default_str();
  app.add_option("--control-rate-hz", config.control_rate_hz, "control ticks per s")->capture_default_str();
  app.add_option("--sensor-rate-hz", config.sensor_rate_hz, "sensor frames per s (integer multiple of the control rate)")
      ->capture_default_str();
  app.add_option("--mode", mode, "lockstep | realtime")->check(CLI::IsMember({"lockstep", "realtime"}))->capture_default_str();
  app.add_option("--actuators", actuators, "ideal (forces from mpc/command) | can (from actuators/state)")
      ->check(CLI::IsMember({"ideal", "can"}))->capture_default_str();
  app.add_option("--lockstep-timeout-ms", lockstep_timeout_ms, "lockstep: wait at most this for a tick's forces")
      ->capture_default_str();
  app.add_option("--resend-ms", resend_ms, "lockstep: re-publish the tick's frame (same seq) this often while waiting")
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
  app.add_option("--limit-tolerance", config.limit_tolerance, "accept |f| <= u_max (1 + this)")->capture_default_str();
  app.add_option("--rtol", rtol, "relative tolerance (CVODES, ARKODE)")->capture_default_str();
  app.add_option("--atol-fraction", atol_fraction, "absolute tolerance, as a fraction of the energy-norm amplitude (CVODES, ARKODE)")
      ->capture_default_str();
  app.add_option("--coordinates", coordinates, "auto | modal | physical (integrator coordinates)")
      ->check(CLI::IsMember({"auto", "modal", "physical"}))->capture_default_str();
  app.add_option("--integrator", method,
                 "cvodes (SUNDIALS CVODES BDF, the default) | arkode (SUNDIALS ARKODE ImEx ARK) | exact (modal "
                 "exponentials, not SUNDIALS)")
      ->check(CLI::IsMember({"cvodes", "arkode", "exact"}))->capture_default_str();
  app.add_flag("--legacy-cvodes", legacy_cvodes,
               "the configuration before the speed-up: stop at every sensor sample, SUNDIALS' own serial vector and "
               "band solver (pair with --rtol 1e-9 --atol-fraction 1e-10 for the old figures)");
  hil::plant::LoadOptions load_options;  // --wind-csv, --gust*, --wind-field*, --ground*, --initial-state, --forces
  hil::plant::add_load_options(app, load_options);
  double late_warning_ms = config.late_warning_s * 1e3;
  app.add_option("--late-warning-ms", late_warning_ms, "real time: a 5005 warning (at most one a second) above this lateness")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--progress-s", config.progress_every_s, "a progress line every this many simulated s (0: none)")
      ->capture_default_str();
  app.add_flag("--json", json, "print the run summary as one JSON object on the last line of stdout");
  hil::dds::ProcessOptions process_options;  // --dds-profiles, --rt-priority
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  config.late_warning_s = late_warning_ms * 1e-3;

  config.seed = seed;
  config.mode = mode == "lockstep" ? hil::plant::TimeMode::kLockstep : hil::plant::TimeMode::kRealTime;
  config.actuators = actuators == "ideal" ? hil::plant::ActuatorSource::kIdeal : hil::plant::ActuatorSource::kCan;
  config.lockstep_timeout_s = lockstep_timeout_ms * 1e-3;
  config.first_tick_timeout_s = peers.timeout_s;
  config.resend_interval_s = resend_ms * 1e-3;

  return hil::dds::run_process("plant_sim", [&] {
    spdlog::info("loading building {}", building);
    const hil::model::PhModel model = hil::model::load_model(building);
    const auto loads = hil::plant::make_loads(model, load_options, seed);
    for (const auto& l : loads) spdlog::info("load: {}", l->describe());
    hil::plant::IntegratorOptions options;
    options.relative_tolerance = rtol;
    options.absolute_tolerance_fraction = atol_fraction;
    options.method = method == "exact"    ? hil::plant::Method::kModalExact
                     : method == "arkode" ? hil::plant::Method::kArkode
                                          : hil::plant::Method::kCvodes;
    if (legacy_cvodes) {
      options.interpolate_outputs = false;
      options.fast_kernels = false;
    }
    options.coordinates = coordinates == "modal"      ? hil::plant::Coordinates::kModal
                          : coordinates == "physical" ? hil::plant::Coordinates::kPhysical
                                                      : hil::plant::Coordinates::kAuto;
    hil::plant::PlantIntegrator integrator(model, options, loads);
    if (load_options.initial_state == "rest") integrator.reset(Eigen::VectorXd::Zero(model.n_state()));
    hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, seed);
    hil::plant::PlantLoop loop(model, integrator, sensors, config);
    spdlog::info("model '{}': {} DOFs, {} states, {} actuators, {} sensors, H0 = {:.3f} J, {} coordinates, {} "
                 "integrator (rtol {:g}, atol fraction {:g})",
                 model.name, model.n_dof(), model.n_state(), model.n_inputs(), model.n_sensors(),
                 integrator.hamiltonian_J(), hil::plant::coordinates_name(integrator.coordinates()),
                 hil::plant::method_name(integrator.method()), rtol, atol_fraction);

    hil::dds::Process process("plant_sim", process_options);  // signals, SCHED_FIFO, participant, health
    process.publish_model_info(hil::plant::make_model_info(model, building, 1.0 / config.control_rate_hz,
                                                           static_cast<double>(loop.sensor_period_ns()) * 1e-9));
    hil::plant::PlantDdsIo io(process, config.actuators);
    hil::plant::ZeroForcesIo zero_forces(io);  // --forces zero: the inputs' stamps, no force
    if (load_options.forces == "zero") spdlog::info("--forces zero: the force inputs are answered, no force acts");
    hil::plant::PlantIo& loop_io = load_options.forces == "zero" ? static_cast<hil::plant::PlantIo&>(zero_forces) : io;
    switch (io.await_peers(peers, config.mode)) {
      case hil::plant::PlantDdsIo::Start::kPeersMissing: return hil::exit_code::kPeersMissing;
      case hil::plant::PlantDdsIo::Start::kStopped: return hil::exit_code::kOk;
      case hil::plant::PlantDdsIo::Start::kGo: break;
    }
    process.report_started(hil::plant::kHealthStarted, loop.describe());
    hil::plant::PlantSummary summary;
    try {
      summary = loop.run(loop_io);
    } catch (const std::runtime_error& e) {  // the integrator failed (its FATAL event is out)
      spdlog::error("{}", e.what());
      io.flush(1s);
      process.flush_health(1s);
      return hil::exit_code::kIntegratorFailed;
    }
    // Every frame and truth sample reaches its readers (the record) before the writers go; a stopped run
    // waits less (the launcher's stop gives 3 s before SIGKILL).
    io.flush(summary.stopped ? 1s : 5s);
    spdlog::info("{}: {:.3f} s simulated in {:.3f} s wall (x{:.1f}), H {:.6g} J -> {:.6g} J, supplied {:.6g} J, "
                 "dissipated {:.6g} J, external {:.6g} J, energy residual {:.3g} J, {} rejected, {} timeouts, "
                 "max lateness {:.3f} ms",
                 summary.stopped ? "stopped" : "done", summary.simulated_s, summary.wall_s, summary.real_time_factor,
                 summary.initial_J, summary.final_J, summary.supplied_J, summary.dissipated_J, summary.external_J,
                 summary.energy_residual_J, summary.forces_rejected, summary.lockstep_timeouts,
                 summary.max_lateness_s * 1e3);
    process.finish(summary.end_stamp_ns, hil::plant::kHealthFinished, summary.to_json(), json, "plant_sim finished: ");
    return hil::exit_code::kOk;
  });
}
