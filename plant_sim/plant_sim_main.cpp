// plant_sim: the plant simulator process. Thin wiring: CLI -> model, loads, integrator, sensors -> PlantLoop
// with DDS topics (docs/plant_sim.md).
//
//   in:  mpc/command (ActuatorCommand, --actuators ideal) or actuators/state (ActuatorState, --actuators can);
//        system/fault (FaultCommand)
//   out: model/info (ModelInfo, transient local), plant/sensors (SensorFrame), plant/truth (PlantTruth),
//        system/health (HealthEvent)
// Logs go to stderr; with --json the last line of stdout is the run's summary as one JSON object.
// Exit codes (idl/registry.hpp): 0 done, 1 failure, 2 bad arguments or building file, 5 peers never matched
// (lockstep start-up), 4 integrator failed.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "idl/dds.hpp"
#include "idl/realtime.hpp"
#include "model/building.hpp"
#include "plant_sim/integrator.hpp"
#include "plant_sim/loads.hpp"
#include "plant_sim/model_identity.hpp"
#include "plant_sim/plant_loop.hpp"
#include "plant_sim/sensors.hpp"

namespace {
using namespace std::chrono_literals;
using hil::plant::ForceInput;

// PlantIo over the typed DDS layer.
class DdsIo final : public hil::plant::PlantIo {
 public:
  DdsIo(hil::dds::Participant& p, hil::plant::ActuatorSource source)
      : source_(source), sensors_(p, hil::dds::topics::kSensors), truth_(p, hil::dds::topics::kTruth),
        health_(p, hil::dds::topics::kHealth), faults_(p, hil::dds::topics::kFault) {
    if (source_ == hil::plant::ActuatorSource::kIdeal)
      commands_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorCommand>>(p, hil::dds::topics::kCommand);
    else
      states_ = std::make_unique<hil::dds::Reader<hil::msg::ActuatorState>>(p, hil::dds::topics::kActuatorState);
  }
  void publish_sensors(const hil::msg::SensorFrame& f) override { sensors_.write(f); }
  void publish_truth(const hil::msg::PlantTruth& t) override { truth_.write(t); }
  void publish_health(const hil::msg::HealthEvent& e) override { health_.write(e); }
  bool next_force_input(ForceInput& in, std::chrono::nanoseconds timeout) override {
    if (commands_) {
      hil::msg::ActuatorCommand c;
      if (!commands_->take(c, timeout)) return false;
      in.stamp_ns = c.stamp_ns();
      in.seq = c.seq();
      in.valid_until_ns = c.valid_until_ns();
      in.force_N = c.force_N();
      return true;
    }
    hil::msg::ActuatorState s;
    if (!states_->take(s, timeout)) return false;
    in.stamp_ns = s.stamp_ns();
    in.seq = s.seq();
    in.valid_until_ns = 0;
    in.force_N = s.force_N();
    return true;
  }
  bool next_fault(hil::msg::FaultCommand& c) override { return faults_.take(c); }

  // Lockstep start-up: the frames must have a reader and the forces a writer before tick 0.
  bool wait_ready(int sensor_readers, int truth_readers, int fault_writers, std::chrono::milliseconds timeout) {
    const bool forces = commands_ ? commands_->wait_for_writers(1, timeout) : states_->wait_for_writers(1, timeout);
    return forces && sensors_.wait_for_readers(sensor_readers, timeout) && truth_.wait_for_readers(truth_readers, timeout) &&
           faults_.wait_for_writers(fault_writers, timeout);
  }
  void flush(std::chrono::milliseconds timeout) {
    sensors_.wait_for_acknowledgments(timeout);
    truth_.wait_for_acknowledgments(timeout);
    health_.wait_for_acknowledgments(timeout);
  }

 private:
  hil::plant::ActuatorSource source_;
  hil::dds::Writer<hil::msg::SensorFrame> sensors_;
  hil::dds::Writer<hil::msg::PlantTruth> truth_;
  hil::dds::Writer<hil::msg::HealthEvent> health_;
  hil::dds::Reader<hil::msg::FaultCommand> faults_;
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorCommand>> commands_;
  std::unique_ptr<hil::dds::Reader<hil::msg::ActuatorState>> states_;
};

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
  spdlog::set_default_logger(spdlog::stderr_color_mt("plant_sim"));
  CLI::App app{"plant_sim: SUNDIALS simulation of the port-Hamiltonian building on DDS (lockstep or real time)"};
  std::string building = default_building(argv[0]);
  uint64_t seed = 1;
  hil::plant::PlantConfig config;
  std::string mode = "lockstep", actuators = "ideal", coordinates = "auto", method = "cvodes", wind_csv, profiles;
  double lockstep_timeout_ms = 2000, resend_ms = 200, startup_timeout_s = 30, rtol = 3e-8, atol_fraction = 3e-9;
  int sensor_readers = 1, truth_readers = 0, fault_writers = 0;
  bool json = false, gust = false, legacy_cvodes = false;
  hil::plant::GustOptions gust_options;
  std::string gust_direction = "x";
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
  app.add_option("--startup-timeout-s", startup_timeout_s,
                 "wait at most this for the peers to match before tick 0 (lockstep: exit 5 after; real time: start "
                 "anyway; 0 in real time: do not wait)")
      ->capture_default_str();
  app.add_option("--wait-sensor-readers", sensor_readers,
                 "wait for this many plant/sensors readers (the estimator, hil-recorder)")
      ->check(CLI::Range(1, 64))->capture_default_str();
  app.add_option("--wait-truth-readers", truth_readers, "also wait for this many plant/truth readers")
      ->check(CLI::Range(0, 64))->capture_default_str();
  app.add_option("--wait-fault-writers", fault_writers, "also wait for this many system/fault writers")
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
  app.add_option("--wind-csv", wind_csv, "wind load time series (format: docs/plant_sim.md, \"Wind CSV\")");
  app.add_flag("--gust", gust, "add a Kaimal gust load (see --gust-*)");
  app.add_option("--gust-nodes", gust_options.nodes, "1-based nodes the gust acts on")->delimiter(',');
  app.add_option("--gust-direction", gust_direction, "x | y | z")->check(CLI::IsMember({"x", "y", "z"}))->capture_default_str();
  app.add_option("--gust-mean-wind-mps", gust_options.mean_wind_speed_mps, "mean wind speed U")->capture_default_str();
  app.add_option("--gust-intensity", gust_options.turbulence_intensity, "turbulence intensity sigma_u / U")->capture_default_str();
  app.add_option("--gust-length-m", gust_options.integral_length_m, "integral length scale L")->capture_default_str();
  app.add_option("--gust-area-m2", gust_options.area_m2, "tributary area per node")->capture_default_str();
  app.add_option("--gust-drag", gust_options.drag_coefficient, "drag coefficient")->capture_default_str();
  app.add_option("--gust-max-frequency-hz", gust_options.max_frequency_hz, "highest synthesised frequency")->capture_default_str();
  app.add_option("--gust-components", gust_options.n_components, "number of harmonics")->capture_default_str();
  double late_warning_ms = config.late_warning_s * 1e3;
  app.add_option("--late-warning-ms", late_warning_ms, "real time: a 5005 warning (at most one a second) above this lateness")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--progress-s", config.progress_every_s, "a progress line every this many simulated s (0: none)")
      ->capture_default_str();
  app.add_option("--dds-profiles", profiles, "QoS profiles file (default: HIL_DDS_PROFILES, deploy/dds/profiles.xml)");
  app.add_flag("--json", json, "print the run summary as one JSON object on the last line of stdout");
  int rt_priority = 0;
  app.add_option("--rt-priority", rt_priority, hil::rt::kHelp)->check(CLI::Range(0, 99))->capture_default_str();
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  config.late_warning_s = late_warning_ms * 1e-3;

  config.seed = seed;
  config.mode = mode == "lockstep" ? hil::plant::TimeMode::kLockstep : hil::plant::TimeMode::kRealTime;
  config.actuators = actuators == "ideal" ? hil::plant::ActuatorSource::kIdeal : hil::plant::ActuatorSource::kCan;
  config.lockstep_timeout_s = lockstep_timeout_ms * 1e-3;
  config.first_tick_timeout_s = startup_timeout_s;
  config.resend_interval_s = resend_ms * 1e-3;

  try {
    spdlog::info("loading building {}", building);
    const hil::model::PhModel model = hil::model::load_model(building);
    std::vector<std::shared_ptr<const hil::plant::ExternalLoad>> loads;
    if (!wind_csv.empty()) loads.push_back(std::make_shared<hil::plant::WindCsvLoad>(model, wind_csv));
    if (gust) {
      gust_options.direction = gust_direction == "x" ? 0 : gust_direction == "y" ? 1 : 2;
      gust_options.seed = seed;
      loads.push_back(std::make_shared<hil::plant::GustLoad>(model, gust_options));
    }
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
    hil::plant::SensorModel sensors = hil::plant::SensorModel::from_model(model, seed);
    hil::plant::PlantLoop loop(model, integrator, sensors, config);
    spdlog::info("model '{}': {} DOFs, {} states, {} actuators, {} sensors, H0 = {:.3f} J, {} coordinates, {} "
                 "integrator (rtol {:g}, atol fraction {:g})",
                 model.name, model.n_dof(), model.n_state(), model.n_inputs(), model.n_sensors(),
                 integrator.hamiltonian_J(), hil::plant::coordinates_name(integrator.coordinates()),
                 hil::plant::method_name(integrator.method()), rtol, atol_fraction);

    hil::dds::ParticipantOptions popt;
    popt.profiles_file = profiles;
    hil::rt::enter_realtime_logged(rt_priority);
    hil::dds::Participant participant("plant_sim", popt);
    hil::dds::Writer<hil::msg::ModelInfo> info_writer(participant, hil::dds::topics::kModelInfo);
    const auto info = hil::plant::make_model_info(model, building, 1.0 / config.control_rate_hz,
                                                  static_cast<double>(loop.sensor_period_ns()) * 1e-9);
    info_writer.write(info);
    spdlog::info("model/info: building hash {}, matrix hash {}", info.building_hash(), info.matrix_hash());
    DdsIo io(participant, config.actuators);

    // Both modes start the clock only once the loop is complete. Lockstep cannot run without its peers (fatal
    // after the timeout); real time starts anyway with a warning (the uncontrolled structure), and does not
    // wait at all with --startup-timeout-s 0.
    const bool lockstep = config.mode == hil::plant::TimeMode::kLockstep;
    if (lockstep || startup_timeout_s > 0) {
      const char* mode_name = lockstep ? "lockstep" : "real time";
      spdlog::info("{}: waiting up to {} s for the peers ({} plant/sensors reader(s), {} plant/truth reader(s), "
                   "{} system/fault writer(s), a {} writer)",
                   mode_name, startup_timeout_s, sensor_readers, truth_readers, fault_writers,
                   actuators == "ideal" ? "mpc/command" : "actuators/state");
      if (!io.wait_ready(sensor_readers, truth_readers, fault_writers, std::chrono::milliseconds(static_cast<int64_t>(startup_timeout_s * 1e3)))) {
        const hil::msg::HealthEvent e = hil::dds::health_event(
            0, "plant_sim", lockstep ? hil::msg::SEVERITY_FATAL : hil::msg::SEVERITY_WARNING,
            hil::plant::kHealthStartupTimeout,
            fmt::format("{} start-up: the peers did not match within {:g} s; start the estimator/mpc (or "
                        "actuator_gw) on the same DDS domain{}",
                        mode_name, startup_timeout_s, lockstep ? "" : "; the real-time clock starts without them"));
        io.publish_health(e);
        if (lockstep) {
          spdlog::error("{}", e.text());
          io.flush(1s);
          return hil::exit_code::kPeersMissing;
        }
        spdlog::warn("{}", e.text());
      }
    }
    hil::plant::PlantSummary summary;
    try {
      summary = loop.run(io);
    } catch (const std::runtime_error& e) {
      spdlog::error("{}", e.what());
      io.flush(1s);
      return hil::exit_code::kIntegratorFailed;
    }
    io.flush(5s);
    spdlog::info("done: {:.3f} s simulated in {:.3f} s wall (x{:.1f}), H {:.6g} J -> {:.6g} J, supplied {:.6g} J, "
                 "dissipated {:.6g} J, external {:.6g} J, energy residual {:.3g} J, {} rejected, {} timeouts, "
                 "max lateness {:.3f} ms",
                 summary.simulated_s, summary.wall_s, summary.real_time_factor, summary.initial_J, summary.final_J,
                 summary.supplied_J, summary.dissipated_J, summary.external_J, summary.energy_residual_J,
                 summary.forces_rejected, summary.lockstep_timeouts, summary.max_lateness_s * 1e3);
    if (json) std::printf("%s\n", summary.to_json().c_str());
    std::fflush(stdout);
    return hil::exit_code::kOk;
  } catch (const hil::InputError& e) {  // a bad building file
    spdlog::error("{}", e.what());
    return hil::exit_code::kUsage;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return hil::exit_code::kFailure;
  }
}
