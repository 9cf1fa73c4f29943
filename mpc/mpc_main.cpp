// mpc: the energy-optimal MPC process (docs/mpc.md). Options and wiring: the model and the controller
// (mpc/mpc_controller.hpp), the process's start-up and end (idl/process_startup.hpp), the topics
// (mpc/mpc_dds_io.hpp) and the process logic (mpc/mpc_loop.hpp, which lists the topics and the rules).
// Exit codes (idl/registry.hpp, hil::exit_code): 0 done, 1 a runtime error, 2 a bad command line or building
// file, 3 (kExitModelMismatch) the plant's model/info differs from this model.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "idl/reader_wait_cli.hpp"
#include "model/building.hpp"
#include "mpc/mpc_dds_io.hpp"

int main(int argc, char** argv) {
  using namespace hil::mpc;
  hil::init_logging("mpc");  // stderr, SPDLOG_LEVEL (idl/logging.hpp)
  CLI::App app{"mpc: energy-optimal model predictive control of an adaptive structure over DDS"};
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string cost = "ph", weight = "hamiltonian", state_source = "estimator";
  double mu = 1e-6, control_rate_hz = 100.0, horizon_s = 0.5, budget_ms = 5.0;
  MpcLoopConfig loop_cfg;
  hil::dds::ReaderWait reader_wait{.health_code = kHealthMpcReadersMissing};
  hil::dds::ProcessOptions process_options;
  bool json = false;
  app.add_option("--building", building, "building file (TOML)")->check(CLI::ExistingFile);
  app.add_option("--cost", cost, "ph: supplied energy u^T y (the paper's); lq: mu |u|^2")
      ->check(CLI::IsMember({"ph", "lq"}));
  app.add_option("--mu", mu, "quadratic cost weight (with --cost lq)")->check(CLI::PositiveNumber);
  app.add_option("--weight", weight, "state weight W")->check(CLI::IsMember({"hamiltonian", "top-storey"}));
  app.add_option("--control-rate-hz", control_rate_hz, "control rate = 1 / prediction step")
      ->check(CLI::Range(1.0, 10000.0));
  app.add_option("--horizon-s", horizon_s, "prediction horizon")->check(CLI::Range(1e-3, 60.0));
  app.add_option("--solve-budget-ms", budget_ms, "wall time allowed per solve")->check(CLI::PositiveNumber);
  app.add_option("--state-source", state_source, "estimator (estimator/state) or truth (plant/truth: tests only)")
      ->check(CLI::IsMember({"estimator", "truth"}));
  app.add_option("--duration-s", loop_cfg.duration_s, "exit after answering the state at this simulation time (0: run)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--idle-exit-s", loop_cfg.idle_exit_s, "exit when no state arrived for this wall time (0: never)")
      ->check(CLI::NonNegativeNumber);
  hil::dds::add_reader_wait_options(app, reader_wait, "--wait-command-readers", "mpc/command",
                                    "plant_sim or actuator_gw, the estimator, hil-recorder");
  app.add_flag("--json", json, "print a JSON summary as the last line");
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  hil::dds::install_stop_signals();  // already during the controller's preparation
  loop_cfg.state_from_truth = state_source == "truth";

  return hil::dds::run_process("mpc", [&] {
    const hil::model::PhModel model = hil::model::load_model(building);
    MpcConfig cfg;
    cfg.control_period_s = 1.0 / control_rate_hz;
    cfg.horizon_steps = std::max(1, static_cast<int>(std::lround(horizon_s * control_rate_hz)));
    cfg.cost = cost == "ph" ? ControlCost::kSuppliedEnergy : ControlCost::kQuadratic;
    cfg.mu = mu;
    cfg.weight = weight == "hamiltonian" ? StateWeight::hamiltonian()
                                         : StateWeight::dof_subset(hil::model::dofs_at_top_level(model));
    cfg.solve_budget_s = budget_ms * 1e-3;
    MpcController controller(model, cfg);  // the OCP's preparation, before DDS
    MpcLoop loop(model, controller, loop_cfg);

    hil::dds::Process process("mpc", process_options);
    DdsMpcIo io(process, model, loop_cfg.state_from_truth);
    std::ostringstream s;
    s << "cost " << cost << (cost == "lq" ? " mu=" + std::to_string(mu) : "") << ", weight " << weight << ", "
      << cfg.horizon_steps << " steps of " << cfg.control_period_s * 1e3 << " ms, " << controller.n_inputs()
      << " inputs, n_state " << controller.n_state() << ", budget " << budget_ms << " ms"
      << (loop_cfg.state_from_truth ? " [state from plant/truth: test mode]" : "");
    spdlog::info("mpc: {}", s.str());
    process.report_started(kHealthMpcStarted, s.str());
    process.await_readers(io.command_writer(), reader_wait);

    const MpcSummary summary = loop.run(io);
    if (summary.model_mismatch)
      return process.stop_on_model_mismatch(kHealthMpcModelMismatch, *summary.model_mismatch, kExitModelMismatch);
    process.finish(summary.last_answered_ns, kHealthMpcFinished, summary.to_json(), json);
    return 0;
  });
}
