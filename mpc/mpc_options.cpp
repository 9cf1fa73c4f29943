#include "mpc/mpc_options.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include "idl/reader_wait_cli.hpp"
#include "idl/command_expiry.hpp"  // kMaxPlanRows

namespace hil::mpc {

void add_mpc_options(CLI::App& app, MpcOptions& o) {
  app.add_option("--building", o.building, "building file (TOML)")->check(CLI::ExistingFile);
  app.add_option("--actuator-model", o.actuator_model,
                 "prediction's actuators: ideal (force = command), lag (first-order force lag per cylinder: "
                 "time_constant_s of the building file, default 5 ms as actuator_gw's), auto (lag when the building "
                 "file gives an actuator time_constant_s or --actuator-time-constant-s is given, else ideal)")
      ->check(CLI::IsMember({"auto", "ideal", "lag"}));
  app.add_option("--actuator-time-constant-s", o.actuator_tau_s,
                 "force-lag time constant of every cylinder in the prediction (as cylinder_sim's --time-constant-s)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--command-delay-periods", o.delay_periods,
                 "whole control periods between a state's stamp and the period its command starts to act "
                 "(0 in lockstep, 1 in the real-time loop: docs/rig-guest.md)")
      ->check(CLI::Range(0, kMaxCommandDelayPeriods));
  app.add_option("--plan-periods", o.plan_periods,
                 "planned inputs sent with each command beyond the first, for a gateway to apply while the next "
                 "command is late (packetized predictive control; 0: none; below the horizon's steps)")
      ->check(CLI::Range(0, static_cast<int>(hil::dds::kMaxPlanRows)));
  app.add_option("--cost", o.cost, "ph: supplied energy u^T y (the paper's); lq: mu |u|^2")
      ->check(CLI::IsMember({"ph", "lq"}));
  app.add_option("--mu", o.mu, "quadratic cost weight (with --cost lq)")->check(CLI::PositiveNumber);
  app.add_option("--weight", o.weight, "state weight W")->check(CLI::IsMember({"hamiltonian", "top-storey"}));
  app.add_option("--control-rate-hz", o.control_rate_hz, "control rate = 1 / prediction step")
      ->check(CLI::Range(1.0, 10000.0));
  app.add_option("--horizon-s", o.horizon_s, "prediction horizon")->check(CLI::Range(1e-3, 60.0));
  app.add_option("--solve-budget-ms", o.budget_ms, "wall time allowed per solve")->check(CLI::PositiveNumber);
  app.add_option("--state-source", o.state_source, "estimator (estimator/state) or truth (plant/truth: tests only)")
      ->check(CLI::IsMember({"estimator", "truth"}));
  app.add_option("--duration-s", o.loop.duration_s, "exit after answering the state at this simulation time (0: run)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--idle-exit-s", o.loop.idle_exit_s, "exit when no state arrived for this wall time (0: never)")
      ->check(CLI::NonNegativeNumber);
  hil::dds::add_reader_wait_options(app, o.reader_wait, "--wait-command-readers", "mpc/command",
                                    "plant_sim or actuator_gw, the estimator, hil-recorder");
  app.add_flag("--json", o.json, "print a JSON summary as the last line");
  app.add_option("--supply-form", o.supply_form,
                 "the pH cost's supplied energy on the grid: midpoint (the paper's) or difference (H(x_k+1) - H(x_k) "
                 "+ the dissipation at the grid state: docs/mpc.md, Smooth inputs)")
      ->check(CLI::IsMember({"midpoint", "difference"}));
  app.add_option("--input-rate-weight", o.input_rate_weight_J,
                 "rho of the input-rate term rho sum ((u_k - u_k-1) / u_max)^2, J (0: none)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--input-acceleration-weight", o.input_acceleration_weight_J,
                 "rho2 of the input-acceleration term rho2 sum ((u_k+1 - 2 u_k + u_k-1) / u_max)^2, J (0: none)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--input-filter-time-constant-s", o.input_filter_tau_s,
                 "first-order low-pass of the command sent, time constant (0: none)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_flag("--input-filter-in-prediction", o.input_filter_in_prediction,
               "the prediction models the command filter (ideal actuators and no command delay only)");
  app.add_option("--prediction-modes", o.prediction_modes,
                 "the OCP's prediction model: full, or the r lowest modes (with the static correction unless "
                 "--prediction-static-correction false); docs/mpc.md, Reduced prediction model")
      ->check([](const std::string& v) -> std::string {
        if (v == "full") return "";
        const bool digits = !v.empty() && v.size() < 7 && std::all_of(v.begin(), v.end(), ::isdigit);
        return digits && std::stoi(v) > 0 ? "" : "'full' or a mode count > 0";
      });
  app.add_option("--prediction-static-correction", o.prediction_static_correction,
                 "with --prediction-modes r: the actuators' static shapes in the reduced model");
  app.add_option("--explicit-max-variables", o.explicit_max_variables,
                 "prepare the explicit form when m N is at most this (0: never; 3 (m N)^2 doubles of memory)")
      ->check(CLI::Range(0, 10000));
  app.add_option("--load-prediction", o.load_prediction,
                 "a persistent load in the prediction: none (the paper's), or estimated (from each pair of consecutive "
                 "states, held over the horizon); docs/mpc.md, Persistent loads")
      ->check(CLI::IsMember({"none", "estimated"}));
  app.add_option("--load-reference", o.load_reference,
                 "with --load-prediction estimated: the cost about zero (the unloaded shape: holds against the load) "
                 "or equilibrium (the energy about the loaded equilibrium: damps about it)")
      ->check(CLI::IsMember({"zero", "equilibrium"}));
  app.add_option("--load-filter-time-constant-s", o.load_filter_tau_s,
                 "low-pass of the load estimate, time constant (0: each period's own)")
      ->check(CLI::Range(0.0, 10.0));
}

bool prediction_has_lag(const MpcOptions& o, const hil::model::Building& building) {
  bool building_taus = false;
  for (const auto& a : building.actuators) building_taus |= a.time_constant_s.has_value();
  return o.actuator_model == "lag" || (o.actuator_model == "auto" && (building_taus || o.actuator_tau_s));
}

MpcConfig make_mpc_config(const MpcOptions& o, const hil::model::Building& building, const hil::model::PhModel& model) {
  MpcConfig cfg;
  if (prediction_has_lag(o, building)) {
    for (const auto& a : building.actuators)
      cfg.actuator_time_constants_s.push_back(
          o.actuator_tau_s.value_or(a.time_constant_s.value_or(kDefaultActuatorTimeConstant_s)));
  }
  cfg.command_delay_periods = o.delay_periods;
  cfg.control_period_s = 1.0 / o.control_rate_hz;
  cfg.horizon_steps = std::max(1, static_cast<int>(std::lround(o.horizon_s * o.control_rate_hz)));
  cfg.plan_rows = o.plan_periods.value_or(std::min(kDefaultPlanPeriods, cfg.horizon_steps - 1));
  cfg.cost = o.cost == "ph" ? ControlCost::kSuppliedEnergy : ControlCost::kQuadratic;
  cfg.mu = o.mu;
  cfg.weight = o.weight == "hamiltonian" ? StateWeight::hamiltonian()
                                         : StateWeight::dof_subset(hil::model::dofs_at_top_level(model));
  cfg.solve_budget_s = o.budget_ms * 1e-3;
  cfg.supply_form = o.supply_form == "difference" ? SupplyForm::kDifference : SupplyForm::kMidpoint;
  cfg.input_rate_weight_J = o.input_rate_weight_J;
  cfg.input_acceleration_weight_J = o.input_acceleration_weight_J;
  cfg.input_filter_time_constant_s = o.input_filter_tau_s;
  cfg.input_filter_in_prediction = o.input_filter_in_prediction;
  cfg.prediction_modes = o.prediction_modes == "full" ? 0 : std::stoi(o.prediction_modes);
  cfg.prediction_static_correction = o.prediction_static_correction;
  cfg.explicit_max_variables = o.explicit_max_variables;
  cfg.load_prediction = o.load_prediction == "estimated";
  cfg.load_reference = o.load_reference == "equilibrium" ? LoadReference::kLoadedEquilibrium : LoadReference::kZero;
  cfg.load_filter_time_constant_s = o.load_filter_tau_s;
  return cfg;
}

MpcLoopConfig make_loop_config(const MpcOptions& o) {
  MpcLoopConfig c = o.loop;
  c.state_from_truth = o.state_source == "truth";
  return c;
}

std::string describe_taus(const std::vector<double>& taus) {
  if (taus.empty()) return "none";
  const auto [lo, hi] = std::minmax_element(taus.begin(), taus.end());
  std::ostringstream s;
  s << *lo * 1e3;
  if (*hi > *lo) s << ".." << *hi * 1e3;
  s << " ms";
  return s.str();
}

std::string describe_mpc(const MpcOptions& o, const MpcConfig& cfg, bool lag, int n_inputs, int n_state) {
  std::ostringstream s;
  s << "cost " << o.cost << (o.cost == "lq" ? " mu=" + std::to_string(o.mu) : "") << ", weight " << o.weight << ", "
    << cfg.horizon_steps << " steps of " << cfg.control_period_s * 1e3 << " ms, " << n_inputs << " inputs, n_state "
    << n_state << ", budget " << o.budget_ms << " ms, actuators "
    << (lag ? "lag (tau " + describe_taus(cfg.actuator_time_constants_s) + ")" : std::string("ideal"))
    << ", command delay " << o.delay_periods << " periods, " << cfg.plan_rows << " planned inputs per command"
    << (o.supply_form == "difference" ? ", supplied energy in the difference form" : "")
    << (o.input_rate_weight_J > 0.0 ? ", input-rate weight " + std::to_string(o.input_rate_weight_J) + " J" : "")
    << (o.input_acceleration_weight_J > 0.0
            ? ", input-acceleration weight " + std::to_string(o.input_acceleration_weight_J) + " J"
            : "")
    << (o.input_filter_tau_s > 0.0 ? ", command filter " + std::to_string(o.input_filter_tau_s * 1e3) + " ms" +
                                         (o.input_filter_in_prediction ? " (predicted)" : "")
                                   : "")
    << (o.prediction_modes != "full" ? ", prediction " + o.prediction_modes + " modes" +
                                           (o.prediction_static_correction ? " + static correction" : "")
                                     : "")
    << (o.load_prediction == "estimated"
            ? ", load estimated and predicted (reference " + o.load_reference +
                  (o.load_filter_tau_s > 0.0 ? ", filter " + std::to_string(o.load_filter_tau_s * 1e3) + " ms" : "") + ")"
            : "")
    << (o.state_source == "truth" ? " [state from plant/truth: test mode]" : "");
  return s.str();
}

}  // namespace hil::mpc
