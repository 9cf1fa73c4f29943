// The CAN configuration from a building file (actuator_gw/can_config.hpp): interfaces, node ids and force
// limits come from the actuators; the cylinder dynamics take the building's per-actuator keys where given and
// the documented defaults otherwise.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "actuator_gw/can_config.hpp"
#include "tests/support/child_process.hpp"

namespace {

std::string portal() {
  std::ifstream in(hil::test::source_dir() + "/tests/fuzz/corpus/building/portal.toml");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(CanConfig, BuildingFileGivesCylindersWithDefaultOrOverriddenDynamics) {
  const std::string text = portal();
  const std::string plain = "can_interface = \"vcan0\", can_node_id = 1 }";
  ASSERT_NE(text.find(plain), std::string::npos);
  const auto c0 = hil::can::parse_can_config_string(text, "portal.toml");
  ASSERT_EQ(c0.cylinders.size(), 1u);
  EXPECT_EQ(c0.cylinders[0].interface, "vcan0");
  EXPECT_EQ(c0.cylinders[0].node_id, 1);
  EXPECT_DOUBLE_EQ(c0.cylinders[0].dynamics.force_max_N, 20e3);
  EXPECT_DOUBLE_EQ(c0.cylinders[0].dynamics.time_constant_s, hil::can::CylinderDynamicsParams::kDefaultTimeConstant_s);
  EXPECT_DOUBLE_EQ(c0.cylinders[0].dynamics.rate_limit_N_per_s,
                   hil::can::CylinderDynamicsParams::kDefaultRateLimit_N_per_s);

  std::string tuned = text;
  tuned.replace(tuned.find(plain), plain.size(),
                "can_interface = \"vcan0\", can_node_id = 1, time_constant_s = 0.02, rate_limit_N_per_s = 5e6 }");
  const auto c1 = hil::can::parse_can_config_string(tuned, "portal.toml");
  EXPECT_DOUBLE_EQ(c1.cylinders[0].dynamics.time_constant_s, 0.02);
  EXPECT_DOUBLE_EQ(c1.cylinders[0].dynamics.rate_limit_N_per_s, 5e6);
}

}  // namespace
