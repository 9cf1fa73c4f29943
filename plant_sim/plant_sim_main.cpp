// plant_sim: the plant simulator process (docs/plant_sim.md). Options and wiring: the options and their
// translation (plant_sim/plant_options.hpp), the model, loads, integrator and sensors -> PlantLoop
// (plant_sim/plant_loop.hpp: the clock and the protocol), its topics PlantDdsIo (plant_sim/plant_dds_io.hpp, which
// lists them), the start-up and end hil::dds::Process (idl/process_startup.hpp). Logs go to stderr (SPDLOG_LEVEL
// honoured); with --json the last line of stdout is the run's summary as one JSON object. SIGINT or SIGTERM end
// the run at the next tick, with its summary, exit 0. Exit codes (idl/registry.hpp): 0 done (or stopped),
// 1 failure, 2 bad arguments or building file, 4 integrator failed, 5 peers never matched (lockstep start-up).
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "model/building.hpp"
#include "plant_sim/model_identity.hpp"
#include "plant_sim/plant_dds_io.hpp"
#include "plant_sim/plant_options.hpp"
#include "plant_sim/sensors.hpp"

int main(int argc, char** argv) {
  using namespace std::chrono_literals;
  namespace plant = hil::plant;
  hil::init_logging("plant_sim");
  CLI::App app{"plant_sim: SUNDIALS simulation of the port-Hamiltonian building on DDS (lockstep or real time)"};
  plant::PlantOptions opt;  // plant_sim/plant_options.hpp
  opt.building = plant::default_building(argv[0]);
  plant::add_plant_options(app, opt);
  hil::dds::ProcessOptions process_options;  // --dds-profiles, --rt-priority
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  const plant::PlantConfig config = plant::make_plant_config(opt);

  return hil::dds::run_process("plant_sim", [&] {
    spdlog::info("loading building {}", opt.building);
    const hil::model::PhModel model = hil::model::load_model(opt.building);
    const auto loads = plant::make_loads(model, opt.loads, opt.seed);
    for (const auto& l : loads) spdlog::info("load: {}", l->describe());
    plant::PlantIntegrator integrator(model, plant::make_integrator_options(opt), loads);
    if (opt.loads.initial_state == "rest") integrator.reset(Eigen::VectorXd::Zero(model.n_state()));
    plant::SensorModel sensors = plant::SensorModel::from_model(model, opt.seed);
    plant::PlantLoop loop(model, integrator, sensors, config);
    spdlog::info("model '{}': {} DOFs, {} states, {} actuators, {} sensors, H0 = {:.3f} J, {} coordinates, {} "
                 "integrator (rtol {:g}, atol fraction {:g})",
                 model.name, model.n_dof(), model.n_state(), model.n_inputs(), model.n_sensors(),
                 integrator.hamiltonian_J(), plant::coordinates_name(integrator.coordinates()),
                 plant::method_name(integrator.method()), opt.rtol, opt.atol_fraction);

    hil::dds::Process process("plant_sim", process_options);  // signals, SCHED_FIFO, participant, health
    process.publish_model_info(plant::make_model_info(model, opt.building, 1.0 / config.control_rate_hz,
                                                      static_cast<double>(loop.sensor_period_ns()) * 1e-9));
    std::vector<std::string> actuator_names;
    for (const auto& a : model.actuators) actuator_names.push_back(a.name);
    const double gateway_timeout_s = opt.gateway_timeout_s > 0 ? opt.gateway_timeout_s : 0.5 * config.lockstep_timeout_s;
    // CAN mode in real time: mpc/command is read too, only to start the clock when the controller answers.
    const bool watch_commands = config.mode == plant::TimeMode::kRealTime &&
                                config.realtime_start == plant::RealtimeStart::kFirstInput &&
                                config.actuators == plant::ActuatorSource::kCan;
    plant::PlantDdsIo io(process, config.actuators, std::move(actuator_names),
                         std::chrono::nanoseconds(static_cast<int64_t>(gateway_timeout_s * 1e9)), watch_commands,
                         config.mode);
    plant::ZeroForcesIo zero_forces(io);  // --forces zero: the inputs' stamps, no force
    if (opt.loads.forces == "zero") spdlog::info("--forces zero: the force inputs are answered, no force acts");
    plant::PlantIo& loop_io = opt.loads.forces == "zero" ? static_cast<plant::PlantIo&>(zero_forces) : io;
    switch (io.await_peers(opt.peers, config.mode)) {
      case plant::PlantDdsIo::Start::kPeersMissing: return hil::exit_code::kPeersMissing;
      case plant::PlantDdsIo::Start::kStopped: return hil::exit_code::kOk;
      case plant::PlantDdsIo::Start::kGo: break;
      case plant::PlantDdsIo::Start::kGoWithoutPeers:  // nobody to answer frame 0: no start handshake
        loop.set_realtime_start(plant::RealtimeStart::kImmediate);
        break;
    }
    process.report_started(plant::kHealthStarted, loop.describe());
    plant::PlantSummary summary;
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
    process.finish(summary.end_stamp_ns, plant::kHealthFinished, summary.to_json(), opt.json, "plant_sim finished: ");
    return hil::exit_code::kOk;
  });
}
