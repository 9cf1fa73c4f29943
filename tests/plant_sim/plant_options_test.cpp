// The plant_sim process's options and their translation (plant_sim/plant_options.hpp): the defaults, PlantConfig
// (mode, actuator source, the timeouts in s, the first tick's timeout = --startup-timeout-s, the late warning),
// IntegratorOptions (method, coordinates, tolerances, --legacy-cvodes), the peers, the load options among them,
// default_building, and the bad values the command line rejects. No DDS: a unit test.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "plant_sim/plant_options.hpp"
#include "tests/support/parse_options.hpp"

namespace {
using hil::plant::PlantOptions;

PlantOptions parse(std::vector<std::string> args) {
  return hil::test::parse_options<PlantOptions>(hil::plant::add_plant_options, std::move(args));
}

TEST(PlantOptions, Defaults) {
  const PlantOptions o = parse({});
  EXPECT_EQ(o.seed, 1u);
  EXPECT_FALSE(o.json);
  EXPECT_EQ(o.peers.sensor_readers, 1);
  EXPECT_EQ(o.peers.truth_readers, 0);
  EXPECT_EQ(o.peers.fault_writers, 0);
  EXPECT_EQ(o.peers.timeout_s, 30.0);
  EXPECT_EQ(o.loads.forces, "input");
  EXPECT_EQ(o.loads.initial_state, "building");

  const hil::plant::PlantConfig c = hil::plant::make_plant_config(o);
  EXPECT_EQ(c.duration_s, 1.0);
  EXPECT_EQ(c.control_rate_hz, 100.0);
  EXPECT_EQ(c.sensor_rate_hz, 1000.0);
  EXPECT_EQ(c.mode, hil::plant::TimeMode::kLockstep);
  EXPECT_EQ(c.actuators, hil::plant::ActuatorSource::kIdeal);
  EXPECT_EQ(c.seed, 1u);
  EXPECT_EQ(c.lockstep_timeout_s, 2.0);
  EXPECT_EQ(c.first_tick_timeout_s, 30.0);
  EXPECT_EQ(c.resend_interval_s, 0.2);
  EXPECT_EQ(c.limit_tolerance, 0.0);
  EXPECT_DOUBLE_EQ(c.late_warning_s, hil::plant::PlantConfig{}.late_warning_s);
  EXPECT_EQ(c.progress_every_s, 0.0);
  EXPECT_EQ(c.realtime_start, hil::plant::RealtimeStart::kFirstInput);
  EXPECT_EQ(c.force_update, hil::plant::ForceUpdate::kTick) << "auto with ideal actuators";

  const hil::plant::IntegratorOptions i = hil::plant::make_integrator_options(o);
  EXPECT_EQ(i.relative_tolerance, 3e-8);
  EXPECT_EQ(i.absolute_tolerance_fraction, 3e-9);
  EXPECT_EQ(i.method, hil::plant::Method::kCvodes);
  EXPECT_EQ(i.coordinates, hil::plant::Coordinates::kAuto);
  EXPECT_TRUE(i.interpolate_outputs);
  EXPECT_TRUE(i.fast_kernels);
}

TEST(PlantOptions, ReachThePlantConfig) {
  const PlantOptions o = parse({"--mode", "realtime", "--actuators", "can", "--seed", "9", "--duration-s", "3",
                                "--control-rate-hz", "200", "--sensor-rate-hz", "2000", "--lockstep-timeout-ms", "500",
                                "--resend-ms", "50", "--startup-timeout-s", "7", "--late-warning-ms", "2",
                                "--limit-tolerance", "0.05", "--progress-s", "0.5", "--json"});
  const hil::plant::PlantConfig c = hil::plant::make_plant_config(o);
  EXPECT_EQ(c.mode, hil::plant::TimeMode::kRealTime);
  EXPECT_EQ(c.actuators, hil::plant::ActuatorSource::kCan);
  EXPECT_EQ(c.seed, 9u);
  EXPECT_EQ(c.duration_s, 3.0);
  EXPECT_EQ(c.control_rate_hz, 200.0);
  EXPECT_EQ(c.sensor_rate_hz, 2000.0);
  EXPECT_EQ(c.lockstep_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(c.resend_interval_s, 0.05);
  EXPECT_EQ(c.first_tick_timeout_s, 7.0);
  EXPECT_EQ(c.late_warning_s, 2e-3);
  EXPECT_EQ(c.limit_tolerance, 0.05);
  EXPECT_EQ(c.progress_every_s, 0.5);
  EXPECT_TRUE(o.json);
  EXPECT_EQ(o.peers.timeout_s, 7.0);
  EXPECT_EQ(hil::plant::make_plant_config(parse({"--realtime-start", "immediate"})).realtime_start,
            hil::plant::RealtimeStart::kImmediate);
  EXPECT_EQ(c.force_update, hil::plant::ForceUpdate::kFrame) << "auto with CAN actuators";
  EXPECT_EQ(hil::plant::make_plant_config(parse({"--actuators", "can", "--force-update", "tick"})).force_update,
            hil::plant::ForceUpdate::kTick);
  EXPECT_EQ(hil::plant::make_plant_config(parse({"--force-update", "frame"})).force_update,
            hil::plant::ForceUpdate::kFrame);
}

TEST(PlantOptions, ReachTheIntegratorOptions) {
  const auto integ = [](std::vector<std::string> args) {
    return hil::plant::make_integrator_options(parse(std::move(args)));
  };
  EXPECT_EQ(integ({"--integrator", "exact"}).method, hil::plant::Method::kModalExact);
  EXPECT_EQ(integ({"--integrator", "arkode"}).method, hil::plant::Method::kArkode);
  EXPECT_EQ(integ({"--integrator", "cvodes"}).method, hil::plant::Method::kCvodes);
  EXPECT_EQ(integ({"--coordinates", "modal"}).coordinates, hil::plant::Coordinates::kModal);
  EXPECT_EQ(integ({"--coordinates", "physical"}).coordinates, hil::plant::Coordinates::kPhysical);
  const hil::plant::IntegratorOptions legacy = integ({"--legacy-cvodes", "--rtol", "1e-9", "--atol-fraction", "1e-10"});
  EXPECT_FALSE(legacy.interpolate_outputs);
  EXPECT_FALSE(legacy.fast_kernels);
  EXPECT_EQ(legacy.method, hil::plant::Method::kCvodes);
  EXPECT_EQ(legacy.relative_tolerance, 1e-9);
  EXPECT_EQ(legacy.absolute_tolerance_fraction, 1e-10);
}

TEST(PlantOptions, PeersAndLoadOptions) {
  const PlantOptions o = parse({"--wait-sensor-readers", "2", "--wait-truth-readers", "3", "--wait-fault-writers", "1",
                                "--forces", "zero", "--initial-state", "rest", "--gust", "--ground", "kanai-tajimi"});
  EXPECT_EQ(o.peers.sensor_readers, 2);
  EXPECT_EQ(o.peers.truth_readers, 3);
  EXPECT_EQ(o.peers.fault_writers, 1);
  EXPECT_EQ(o.loads.forces, "zero");
  EXPECT_EQ(o.loads.initial_state, "rest");
  EXPECT_TRUE(o.loads.gust);
  EXPECT_EQ(o.loads.ground, "kanai-tajimi");
}

TEST(PlantOptions, RejectsBadValues) {
  EXPECT_THROW(parse({"--mode", "fast"}), CLI::ParseError);
  EXPECT_THROW(parse({"--actuators", "none"}), CLI::ParseError);
  EXPECT_THROW(parse({"--realtime-start", "later"}), CLI::ParseError);
  EXPECT_THROW(parse({"--force-update", "never"}), CLI::ParseError);
  EXPECT_THROW(parse({"--coordinates", "polar"}), CLI::ParseError);
  EXPECT_THROW(parse({"--integrator", "rk4"}), CLI::ParseError);
  EXPECT_THROW(parse({"--wait-sensor-readers", "0"}), CLI::ParseError);
  EXPECT_THROW(parse({"--wait-sensor-readers", "65"}), CLI::ParseError);
  EXPECT_THROW(parse({"--wait-truth-readers", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--late-warning-ms", "-1"}), CLI::ParseError);
  EXPECT_THROW(parse({"--seed", "x"}), CLI::ParseError);
  EXPECT_THROW(parse({"--forces", "half"}), CLI::ParseError);
  EXPECT_THROW(parse({"--initial-state", "moving"}), CLI::ParseError);
}

TEST(PlantOptions, DefaultBuildingBesideTheExecutablesRoot) {
  namespace fs = std::filesystem;
  const fs::path root = fs::temp_directory_path() / ("plant_options_test_" + std::to_string(::getpid()));
  fs::create_directories(root / "build" / "bin");
  const fs::path exe = root / "build" / "bin" / "plant_sim";
  std::ofstream(exe) << "";
  // Without the building file there: the relative path.
  EXPECT_EQ(hil::plant::default_building(exe.c_str()), "deploy/buildings/paper-6storey.toml");
  EXPECT_EQ(hil::plant::default_building("no/such/plant_sim"), "deploy/buildings/paper-6storey.toml");
  fs::create_directories(root / "deploy" / "buildings");
  std::ofstream(root / "deploy" / "buildings" / "paper-6storey.toml") << "";
  EXPECT_EQ(hil::plant::default_building(exe.c_str()),
            (fs::canonical(root) / "deploy" / "buildings" / "paper-6storey.toml").string());
  fs::remove_all(root);
}

}  // namespace
