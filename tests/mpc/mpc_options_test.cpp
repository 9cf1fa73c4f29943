// The mpc process's options and their translation (mpc/mpc_options.hpp): the defaults, the prediction's
// actuator model (auto with and without the building file's time constants, --actuator-time-constant-s over
// the building's, ideal and lag), the horizon's rounding, the cost and the top-storey weight, the loop's
// configuration, the start-up line, and the bad values the command line rejects. No DDS: a unit test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <string>
#include <vector>

#include "actuator_gw/cylinder_dynamics.hpp"
#include "model/building.hpp"
#include "mpc/mpc_options.hpp"
#include "tests/model/test_paths.hpp"
#include "tests/support/parse_options.hpp"

namespace {
using hil::mpc::MpcOptions;

MpcOptions parse(std::vector<std::string> args) {
  return hil::test::parse_options<MpcOptions>(hil::mpc::add_mpc_options, std::move(args));
}


// The paper's tower, parsed once (its actuators have no time_constant_s) and assembled.
const hil::model::Building& paper_building() {
  static const hil::model::Building b = hil::model::parse_building_file(hil::test::paper_building());
  return b;
}
const hil::model::PhModel& paper_model() {
  static const hil::model::PhModel m = hil::model::assemble_model(paper_building());
  return m;
}

std::vector<double> taus(const MpcOptions& o, const hil::model::Building& b) {
  return hil::mpc::make_mpc_config(o, b, paper_model()).actuator_time_constants_s;
}

TEST(MpcOptions, Defaults) {
  const MpcOptions o = parse({});
  EXPECT_EQ(o.building, "deploy/buildings/paper-6storey.toml");
  EXPECT_EQ(o.cost, "ph");
  EXPECT_EQ(o.mu, 1e-6);
  EXPECT_EQ(o.weight, "hamiltonian");
  EXPECT_EQ(o.state_source, "estimator");
  EXPECT_EQ(o.actuator_model, "auto");
  EXPECT_FALSE(o.actuator_tau_s.has_value());
  EXPECT_EQ(o.delay_periods, 0);
  EXPECT_FALSE(o.json);
  EXPECT_EQ(o.loop.duration_s, 0.0);
  EXPECT_EQ(o.loop.idle_exit_s, 0.0);
  EXPECT_EQ(o.reader_wait.count, 0);
  EXPECT_EQ(o.reader_wait.timeout_s, 30.0);
  EXPECT_EQ(o.reader_wait.health_code, hil::mpc::kHealthMpcReadersMissing);

  const hil::mpc::MpcConfig c = hil::mpc::make_mpc_config(o, paper_building(), paper_model());
  EXPECT_EQ(c.control_period_s, 0.01);
  EXPECT_EQ(c.horizon_steps, 50);
  EXPECT_EQ(c.cost, hil::mpc::ControlCost::kSuppliedEnergy);
  EXPECT_EQ(c.weight.kind, hil::mpc::StateWeight::Kind::kHamiltonian);
  EXPECT_EQ(c.solve_budget_s, 5e-3);
  EXPECT_TRUE(c.actuator_time_constants_s.empty());
  EXPECT_EQ(c.command_delay_periods, 0);
  EXPECT_FALSE(hil::mpc::make_loop_config(o).state_from_truth);
}

TEST(MpcOptions, TheDefaultTimeConstantIsTheSimulatedCylinders) {
  EXPECT_EQ(hil::mpc::kDefaultActuatorTimeConstant_s, hil::can::CylinderDynamicsParams::kDefaultTimeConstant_s);
}

TEST(MpcOptions, AutoIsIdealWithoutTimeConstantsAndLagWithThem) {
  const hil::model::Building& plain = paper_building();
  ASSERT_GE(plain.actuators.size(), 2u);
  const MpcOptions o = parse({});
  EXPECT_FALSE(hil::mpc::prediction_has_lag(o, plain));
  EXPECT_TRUE(taus(o, plain).empty());

  // One actuator of the building file with a time constant: every cylinder lagged, the others at the
  // cylinders' default of 5 ms.
  hil::model::Building one = plain;
  one.actuators[1].time_constant_s = 0.02;
  EXPECT_TRUE(hil::mpc::prediction_has_lag(o, one));
  const std::vector<double> t = taus(o, one);
  ASSERT_EQ(t.size(), one.actuators.size());
  EXPECT_EQ(t[0], 0.005);
  EXPECT_EQ(t[1], 0.02);
  for (size_t i = 2; i < t.size(); ++i) EXPECT_EQ(t[i], 0.005);

  // --actuator-time-constant-s alone turns auto into lag, and overrides the building file's.
  const MpcOptions given = parse({"--actuator-time-constant-s", "0.05"});
  EXPECT_TRUE(hil::mpc::prediction_has_lag(given, plain));
  EXPECT_EQ(taus(given, plain), std::vector<double>(plain.actuators.size(), 0.05));
  EXPECT_EQ(taus(given, one), std::vector<double>(one.actuators.size(), 0.05));
  // ... and so does a given 0 (a lag model with zero time constants).
  EXPECT_TRUE(hil::mpc::prediction_has_lag(parse({"--actuator-time-constant-s", "0"}), plain));
}

TEST(MpcOptions, IdealAndLagAreChosen) {
  hil::model::Building one = paper_building();
  one.actuators[0].time_constant_s = 0.02;
  const MpcOptions ideal = parse({"--actuator-model", "ideal", "--actuator-time-constant-s", "0.05"});
  EXPECT_FALSE(hil::mpc::prediction_has_lag(ideal, one));
  EXPECT_TRUE(taus(ideal, one).empty());

  const MpcOptions lag = parse({"--actuator-model", "lag"});
  EXPECT_TRUE(hil::mpc::prediction_has_lag(lag, paper_building()));
  EXPECT_EQ(taus(lag, paper_building()), std::vector<double>(paper_building().actuators.size(), 0.005));
  EXPECT_EQ(taus(lag, one)[0], 0.02);
}

TEST(MpcOptions, HorizonIsRoundedToWholeStepsAndAtLeastOne) {
  const auto steps = [](std::vector<std::string> args) {
    return hil::mpc::make_mpc_config(parse(std::move(args)), paper_building(), paper_model()).horizon_steps;
  };
  EXPECT_EQ(steps({"--horizon-s", "0.026"}), 3);                            // 2.6
  EXPECT_EQ(steps({"--horizon-s", "0.024"}), 2);                            // 2.4
  EXPECT_EQ(steps({"--horizon-s", "0.5", "--control-rate-hz", "333"}), 167);  // 166.5, half away from zero
  EXPECT_EQ(steps({"--horizon-s", "0.001"}), 1);                            // 0.1 rounds to 0: one step
  // The default plan fits the horizon: no planned input beyond a one-step horizon.
  EXPECT_EQ(hil::mpc::make_mpc_config(parse({"--horizon-s", "0.001"}), paper_building(), paper_model()).plan_rows, 0);
  const hil::mpc::MpcConfig c =
      hil::mpc::make_mpc_config(parse({"--control-rate-hz", "200"}), paper_building(), paper_model());
  EXPECT_EQ(c.control_period_s, 1.0 / 200.0);
  EXPECT_EQ(c.horizon_steps, 100);
}

TEST(MpcOptions, CostWeightBudgetDelayAndLoop) {
  const MpcOptions o = parse({"--cost", "lq", "--mu", "2e-5", "--weight", "top-storey", "--solve-budget-ms", "12",
                              "--command-delay-periods", "1", "--state-source", "truth", "--duration-s", "2",
                              "--idle-exit-s", "30", "--wait-command-readers", "2", "--startup-timeout-s", "5",
                              "--json"});
  const hil::mpc::MpcConfig c = hil::mpc::make_mpc_config(o, paper_building(), paper_model());
  EXPECT_EQ(c.cost, hil::mpc::ControlCost::kQuadratic);
  EXPECT_EQ(c.mu, 2e-5);
  EXPECT_EQ(c.solve_budget_s, 12e-3);
  EXPECT_EQ(c.command_delay_periods, 1);
  EXPECT_EQ(c.plan_rows, hil::mpc::kDefaultPlanPeriods);  // packetized predictive control, on by default
  EXPECT_EQ(hil::mpc::make_mpc_config(parse({"--plan-periods", "5"}), paper_building(), paper_model()).plan_rows, 5);
  EXPECT_EQ(c.weight.kind, hil::mpc::StateWeight::Kind::kDofSubset);
  EXPECT_EQ(c.weight.dofs, hil::model::dofs_at_top_level(paper_model()));
  EXPECT_FALSE(c.weight.dofs.empty());
  const hil::mpc::MpcLoopConfig l = hil::mpc::make_loop_config(o);
  EXPECT_TRUE(l.state_from_truth);
  EXPECT_EQ(l.duration_s, 2.0);
  EXPECT_EQ(l.idle_exit_s, 30.0);
  EXPECT_EQ(o.reader_wait.count, 2);
  EXPECT_EQ(o.reader_wait.timeout_s, 5.0);
  EXPECT_TRUE(o.json);
}

TEST(MpcOptions, DescribesTheTimeConstantsAndTheStartUp) {
  EXPECT_EQ(hil::mpc::describe_taus({}), "none");
  EXPECT_EQ(hil::mpc::describe_taus({0.005, 0.005}), "5 ms");
  EXPECT_EQ(hil::mpc::describe_taus({0.02, 0.005, 0.01}), "5..20 ms");

  const MpcOptions o = parse({});
  const hil::mpc::MpcConfig c = hil::mpc::make_mpc_config(o, paper_building(), paper_model());
  EXPECT_EQ(hil::mpc::describe_mpc(o, c, false, 28, 304),
            "cost ph, weight hamiltonian, 50 steps of 10 ms, 28 inputs, n_state 304, budget 5 ms, actuators ideal, "
            "command delay 0 periods, 2 planned inputs per command");
  const MpcOptions t = parse({"--cost", "lq", "--actuator-model", "lag", "--command-delay-periods", "1",
                              "--state-source", "truth", "--solve-budget-ms", "1000", "--plan-periods", "0"});
  const hil::mpc::MpcConfig ct = hil::mpc::make_mpc_config(t, paper_building(), paper_model());
  EXPECT_EQ(hil::mpc::describe_mpc(t, ct, true, 28, 304),
            "cost lq mu=0.000001, weight hamiltonian, 50 steps of 10 ms, 28 inputs, n_state 304, budget 1000 ms, "
            "actuators lag (tau 5 ms), command delay 1 periods, 0 planned inputs per command [state from plant/truth: "
            "test mode]");
}

// Smooth inputs: off by default (the paper's problem), each option reaches the controller's configuration.
TEST(MpcOptions, SmoothInputOptions) {
  const hil::mpc::MpcConfig d = hil::mpc::make_mpc_config(parse({}), paper_building(), paper_model());
  EXPECT_EQ(d.supply_form, hil::mpc::SupplyForm::kMidpoint);
  EXPECT_EQ(d.input_rate_weight_J, 0.0);
  EXPECT_EQ(d.input_acceleration_weight_J, 0.0);
  EXPECT_EQ(d.input_filter_time_constant_s, 0.0);
  EXPECT_FALSE(d.input_filter_in_prediction);
  const MpcOptions o = parse({"--supply-form", "difference", "--input-rate-weight", "10", "--input-acceleration-weight", "4",
                              "--input-filter-time-constant-s", "0.02", "--input-filter-in-prediction"});
  const hil::mpc::MpcConfig c = hil::mpc::make_mpc_config(o, paper_building(), paper_model());
  EXPECT_EQ(c.supply_form, hil::mpc::SupplyForm::kDifference);
  EXPECT_EQ(c.input_rate_weight_J, 10.0);
  EXPECT_EQ(c.input_acceleration_weight_J, 4.0);
  EXPECT_EQ(c.input_filter_time_constant_s, 0.02);
  EXPECT_TRUE(c.input_filter_in_prediction);
  EXPECT_NE(hil::mpc::describe_mpc(o, c, false, 28, 304).find("input-rate weight 10"), std::string::npos);
  EXPECT_THROW(parse({"--supply-form", "trapezoid"}), CLI::ParseError);
  EXPECT_THROW(parse({"--input-rate-weight", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--input-acceleration-weight", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--input-filter-time-constant-s", "-0.01"}), CLI::ParseError);
}

TEST(MpcOptions, PredictionModelOptions) {
  const hil::mpc::MpcConfig d = hil::mpc::make_mpc_config(parse({}), paper_building(), paper_model());
  EXPECT_EQ(d.prediction_modes, 0);  // the full model
  EXPECT_TRUE(d.prediction_static_correction);
  EXPECT_EQ(d.explicit_max_variables, hil::mpc::OcpSpec{}.explicit_max_variables);
  const MpcOptions o = parse({"--prediction-modes", "10", "--explicit-max-variables", "2800"});
  const hil::mpc::MpcConfig c = hil::mpc::make_mpc_config(o, paper_building(), paper_model());
  EXPECT_EQ(c.prediction_modes, 10);
  EXPECT_TRUE(c.prediction_static_correction);
  EXPECT_EQ(c.explicit_max_variables, 2800);
  EXPECT_NE(hil::mpc::describe_mpc(o, c, false, 28, 304).find("prediction 10 modes + static correction"),
            std::string::npos);
  EXPECT_EQ(hil::mpc::describe_mpc(parse({}), d, false, 28, 304).find("prediction"), std::string::npos);
  EXPECT_FALSE(hil::mpc::make_mpc_config(parse({"--prediction-modes", "5", "--prediction-static-correction", "false"}),
                                         paper_building(), paper_model())
                   .prediction_static_correction);
  EXPECT_EQ(hil::mpc::make_mpc_config(parse({"--prediction-modes", "full"}), paper_building(), paper_model())
                .prediction_modes,
            0);
  EXPECT_THROW(parse({"--prediction-modes", "0"}), CLI::ParseError);
  EXPECT_THROW(parse({"--prediction-modes", "ten"}), CLI::ParseError);
  EXPECT_THROW(parse({"--prediction-modes", "-3"}), CLI::ParseError);
  EXPECT_THROW(parse({"--explicit-max-variables", "-1"}), CLI::ParseError);
}

TEST(MpcOptions, PersistentLoadOptions) {
  const hil::mpc::MpcConfig d = hil::mpc::make_mpc_config(parse({}), paper_building(), paper_model());
  EXPECT_FALSE(d.load_prediction);  // off: the paper's prediction
  EXPECT_EQ(d.load_reference, hil::mpc::LoadReference::kZero);
  EXPECT_EQ(d.load_filter_time_constant_s, 0.0);
  EXPECT_EQ(hil::mpc::describe_mpc(parse({}), d, false, 28, 304).find("load"), std::string::npos);
  const MpcOptions o = parse({"--load-prediction", "estimated", "--load-reference", "equilibrium",
                              "--load-filter-time-constant-s", "0.05"});
  const hil::mpc::MpcConfig c = hil::mpc::make_mpc_config(o, paper_building(), paper_model());
  EXPECT_TRUE(c.load_prediction);
  EXPECT_EQ(c.load_reference, hil::mpc::LoadReference::kLoadedEquilibrium);
  EXPECT_DOUBLE_EQ(c.load_filter_time_constant_s, 0.05);
  EXPECT_NE(hil::mpc::describe_mpc(o, c, false, 28, 304).find("load estimated and predicted (reference equilibrium"),
            std::string::npos);
  EXPECT_EQ(hil::mpc::make_mpc_config(parse({"--load-prediction", "estimated"}), paper_building(), paper_model())
                .load_reference,
            hil::mpc::LoadReference::kZero);
  EXPECT_THROW(parse({"--load-prediction", "known"}), CLI::ParseError);
  EXPECT_THROW(parse({"--load-reference", "mean"}), CLI::ParseError);
  EXPECT_THROW(parse({"--load-filter-time-constant-s", "-1"}), CLI::ParseError);
}

TEST(MpcOptions, RejectsBadValues) {
  EXPECT_THROW(parse({"--building", "no/such/building.toml"}), CLI::ParseError);
  EXPECT_NO_THROW(parse({"--building", hil::test::paper_building()}));
  EXPECT_THROW(parse({"--actuator-model", "fast"}), CLI::ParseError);
  EXPECT_THROW(parse({"--actuator-time-constant-s", "-0.001"}), CLI::ParseError);
  EXPECT_THROW(parse({"--actuator-time-constant-s", "11"}), CLI::ParseError);
  EXPECT_THROW(parse({"--command-delay-periods", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--command-delay-periods", std::to_string(hil::mpc::kMaxCommandDelayPeriods + 1)}),
               CLI::ParseError);
  EXPECT_NO_THROW(parse({"--command-delay-periods", std::to_string(hil::mpc::kMaxCommandDelayPeriods)}));
  EXPECT_THROW(parse({"--cost", "l1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--mu", "0"}), CLI::ParseError);
  EXPECT_THROW(parse({"--weight", "top"}), CLI::ParseError);
  EXPECT_THROW(parse({"--control-rate-hz", "0.5"}), CLI::ParseError);
  EXPECT_THROW(parse({"--control-rate-hz", "20000"}), CLI::ParseError);
  EXPECT_THROW(parse({"--horizon-s", "0"}), CLI::ParseError);
  EXPECT_THROW(parse({"--horizon-s", "61"}), CLI::ParseError);
  EXPECT_THROW(parse({"--solve-budget-ms", "0"}), CLI::ParseError);
  EXPECT_THROW(parse({"--state-source", "wind"}), CLI::ParseError);
  EXPECT_THROW(parse({"--duration-s", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--idle-exit-s", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--wait-command-readers", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--startup-timeout-s", "4000"}), CLI::ParseError);
}

}  // namespace
