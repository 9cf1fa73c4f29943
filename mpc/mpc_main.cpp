// mpc: the energy-optimal MPC process (docs/mpc.md). Options and wiring: the model and the controller
// (mpc/mpc_controller.hpp), the process's start-up and end (idl/process_startup.hpp), the topics
// (mpc/mpc_dds_io.hpp) and the process logic (mpc/mpc_loop.hpp, which lists the topics and the rules).
// Exit codes (idl/registry.hpp, hil::exit_code): 0 done, 1 a runtime error, 2 a bad command line or building
// file, 3 (kExitModelMismatch) the plant's model/info differs from this model.
#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "actuator_gw/cylinder_dynamics.hpp"  // the cylinders' default time constant (header constant only)
#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "idl/reader_wait_cli.hpp"
#include "model/building.hpp"
#include "mpc/mpc_dds_io.hpp"

namespace {
// "5 ms" when all are equal, else "min..max ms".
std::string describe_taus(const std::vector<double>& taus) {
  if (taus.empty()) return "none";
  const auto [lo, hi] = std::minmax_element(taus.begin(), taus.end());
  std::ostringstream s;
  s << *lo * 1e3;
  if (*hi > *lo) s << ".." << *hi * 1e3;
  s << " ms";
  return s.str();
}
}  // namespace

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
  std::string actuator_model = "auto";
  std::optional<double> actuator_tau_s;
  int delay_periods = 0;
  app.add_option("--building", building, "building file (TOML)")->check(CLI::ExistingFile);
  app.add_option("--actuator-model", actuator_model,
                 "prediction's actuators: ideal (force = command), lag (first-order force lag per cylinder: "
                 "time_constant_s of the building file, default 5 ms as actuator_gw's), auto (lag when the building "
                 "file gives an actuator time_constant_s or --actuator-time-constant-s is given, else ideal)")
      ->check(CLI::IsMember({"auto", "ideal", "lag"}));
  app.add_option("--actuator-time-constant-s", actuator_tau_s,
                 "force-lag time constant of every cylinder in the prediction (as cylinder_sim's --time-constant-s)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--command-delay-periods", delay_periods,
                 "whole control periods between a state's stamp and the period its command starts to act "
                 "(0 in lockstep, 1 in the real-time loop: docs/rig-guest.md)")
      ->check(CLI::Range(0, kMaxCommandDelayPeriods));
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
    const hil::model::Building parsed = hil::model::parse_building_file(building);
    const hil::model::PhModel model = hil::model::assemble_model(parsed);
    MpcConfig cfg;
    bool building_taus = false;
    for (const auto& a : parsed.actuators) building_taus |= a.time_constant_s.has_value();
    const bool lag = actuator_model == "lag" || (actuator_model == "auto" && (building_taus || actuator_tau_s));
    if (lag) {
      for (const auto& a : parsed.actuators)
        cfg.actuator_time_constants_s.push_back(
            actuator_tau_s.value_or(a.time_constant_s.value_or(hil::can::CylinderDynamicsParams::kDefaultTimeConstant_s)));
    }
    cfg.command_delay_periods = delay_periods;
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
      << " inputs, n_state " << controller.n_state() << ", budget " << budget_ms << " ms, actuators "
      << (lag ? "lag (tau " + describe_taus(cfg.actuator_time_constants_s) + ")" : std::string("ideal"))
      << ", command delay " << delay_periods << " periods"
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
