#pragma once
// The mpc process's command line and its translation into the controller's and the loop's configuration
// (mpc/mpc_main.cpp adds the process options of idl/process_startup.hpp to it): every option and its default
// in one place, so that tests/mpc/mpc_options_test.cpp parses the same options the process does and checks the
// translation without DDS. docs/mpc.md "MPC process" lists the options.
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "idl/dds.hpp"  // hil::dds::ReaderWait (the struct only; the reader wait options of idl/reader_wait_cli.hpp)
#include "model/building.hpp"
#include "model/ph_model.hpp"
#include "mpc/health_codes.hpp"
#include "mpc/mpc_controller.hpp"
#include "mpc/mpc_loop.hpp"

namespace hil::mpc {

// The prediction's time constant of a cylinder the building file gives none: the simulated cylinders' default
// (hil::can::CylinderDynamicsParams::kDefaultTimeConstant_s, actuator_gw/cylinder_dynamics.hpp, which the mpc
// does not link; tests/mpc/mpc_options_test.cpp checks that the two are equal).
inline constexpr double kDefaultActuatorTimeConstant_s = 0.005;

// Planned inputs sent with each command beyond the first (MpcConfig::plan_rows): two cover a command up to
// two periods late at the gateway (docs/mpc.md, "Planned inputs").
inline constexpr int kDefaultPlanPeriods = 2;

struct MpcOptions {
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string cost = "ph";              // ph | lq
  double mu = 1e-6;                     // with --cost lq
  std::string weight = "hamiltonian";   // hamiltonian | top-storey
  std::string state_source = "estimator";  // estimator | truth
  double control_rate_hz = 100.0;
  double horizon_s = 0.5;
  double budget_ms = 5.0;               // --solve-budget-ms
  std::string actuator_model = "auto";  // auto | ideal | lag
  std::optional<double> actuator_tau_s; // --actuator-time-constant-s
  int delay_periods = 0;                // --command-delay-periods
  // --plan-periods (docs/mpc.md, "Planned inputs"); not given: kDefaultPlanPeriods, fewer if the horizon is
  // shorter (a value given and not below the horizon's steps is refused by the controller).
  std::optional<int> plan_periods;
  bool json = false;
  // Smooth inputs (docs/mpc.md, "Smooth inputs"; all off by default, the paper's problem).
  std::string supply_form = "midpoint";  // --supply-form midpoint | difference
  double input_rate_weight_J = 0.0;      // --input-rate-weight
  double input_acceleration_weight_J = 0.0;  // --input-acceleration-weight
  double input_filter_tau_s = 0.0;       // --input-filter-time-constant-s
  bool input_filter_in_prediction = false;  // --input-filter-in-prediction
  // The prediction model (docs/mpc.md, "Reduced prediction model"): full, or r modes (MpcConfig::prediction_modes).
  std::string prediction_modes = "full";    // --prediction-modes full | r
  bool prediction_static_correction = true;  // --prediction-static-correction true | false
  int explicit_max_variables = OcpSpec{}.explicit_max_variables;  // --explicit-max-variables
  // Persistent loads (docs/mpc.md, "Persistent loads"; off by default: the paper's prediction).
  std::string load_prediction = "none";       // --load-prediction none | estimated
  std::string load_reference = "zero";        // --load-reference zero | equilibrium
  double load_filter_tau_s = 0.0;             // --load-filter-time-constant-s
  MpcLoopConfig loop;                   // --duration-s, --idle-exit-s (state_from_truth: make_loop_config)
  hil::dds::ReaderWait reader_wait{.health_code = kHealthMpcReadersMissing};  // --wait-command-readers, --startup-timeout-s
};

// Adds the options to `app`, writing into `options` (which must outlive the parse), in the order of the
// process's --help.
void add_mpc_options(CLI::App& app, MpcOptions& options);

// Whether the prediction models the cylinders' force lag: --actuator-model lag; auto when the building file
// gives any actuator a time_constant_s or --actuator-time-constant-s is given; never with ideal.
bool prediction_has_lag(const MpcOptions& options, const hil::model::Building& building);

// The controller's configuration from the options, the parsed building file and its model (assembled from
// it): with the lag (prediction_has_lag) one time constant per actuator, --actuator-time-constant-s if given,
// else the building file's time_constant_s, else kDefaultActuatorTimeConstant_s (5 ms); the horizon
// round(horizon_s * control_rate_hz) steps, at least 1; the top-storey weight on dofs_at_top_level(model).
MpcConfig make_mpc_config(const MpcOptions& options, const hil::model::Building& building,
                          const hil::model::PhModel& model);

// The loop's configuration: options.loop with state_from_truth = (--state-source truth).
MpcLoopConfig make_loop_config(const MpcOptions& options);

// "5 ms" when all are equal, else "min..max ms"; "none" for no actuator.
std::string describe_taus(const std::vector<double>& taus);

// The start-up line (logged as "mpc: ..." and the text of kHealthMpcStarted): cost, weight, horizon, sizes,
// budget, actuator model, command delay, the truth test mode.
std::string describe_mpc(const MpcOptions& options, const MpcConfig& config, bool lag, int n_inputs, int n_state);

}  // namespace hil::mpc
