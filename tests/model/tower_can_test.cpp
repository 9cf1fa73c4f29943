// The towers' CAN sections as actuator_gw sees them: deploy/buildings/tower-{12,24,48}.toml load through
// actuator_gw's configuration loader (load_can_config), and every interface's bus load, as actuator_gw's
// Gateway counts it (the frames it sends and receives over its one-second window) against simulated cylinder
// nodes answering on an in-process bus at 100 Hz, stays at or below 50 %. Also: the generator's default
// (model/tower.hpp, kTowerCylindersPerInterface) is the largest group that fits, and the paper file's single
// bus does not.
#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <memory>

#include "actuator_gw/can_config.hpp"
#include "actuator_gw/cylinder_node.hpp"
#include "actuator_gw/gateway.hpp"
#include "model/tower.hpp"
#include "tests/model/test_paths.hpp"

namespace {

using namespace hil::can;
constexpr int64_t kPeriodNs = 10'000'000;  // 100 Hz, the loop's control rate

// The Gateway with one simulated node per cylinder; the bus of each interface carries its frames to every node
// of that interface and their answers back. Returns the bus load per interface after `seconds` of commands.
std::vector<double> measured_bus_load(const CanConfig& config, double seconds) {
  GatewayOptions options;
  options.control_period_s = 1e-9 * kPeriodNs;
  Gateway gw(config, options);
  const auto& names = gw.interfaces();
  std::vector<std::size_t> iface_of;
  std::vector<std::unique_ptr<CylinderNode>> nodes;
  for (const auto& c : config.cylinders) {
    CylinderNodeConfig nc;
    nc.name = c.name;
    nc.node_id = static_cast<uint8_t>(c.node_id);
    nc.dynamics = c.dynamics;
    nodes.push_back(std::make_unique<CylinderNode>(nc));
    iface_of.push_back(static_cast<std::size_t>(std::find(names.begin(), names.end(), c.interface) - names.begin()));
  }
  int64_t now = 0;
  std::function<void(const std::vector<OutgoingFrame>&)> deliver;
  auto to_gateway = [&](std::size_t node, const std::vector<CanFrame>& frames) {
    for (const auto& f : frames) deliver(gw.on_frame({iface_of[node], f, 0}, now));
  };
  deliver = [&](const std::vector<OutgoingFrame>& frames) {
    for (const auto& o : frames)
      for (std::size_t i = 0; i < nodes.size(); ++i)
        if (iface_of[i] == o.interface_index) to_gateway(i, nodes[i]->receive(o.frame));
  };
  deliver(gw.start(now));
  for (std::size_t i = 0; i < nodes.size(); ++i) to_gateway(i, nodes[i]->power_on(0.0));
  const auto periods = static_cast<int>(seconds * 1e9 / static_cast<double>(kPeriodNs));
  for (int k = 0; k < periods; ++k) {
    CommandSample s;
    s.stamp_ns = static_cast<uint64_t>(now);
    s.seq = static_cast<uint64_t>(k);
    s.force_N.assign(config.cylinders.size(), 1000.0);
    s.valid_until_ns = s.stamp_ns + 2 * kPeriodNs;
    deliver(gw.on_command(s, now));
    now += kPeriodNs;
    for (std::size_t i = 0; i < nodes.size(); ++i) to_gateway(i, nodes[i]->poll(1e-9 * static_cast<double>(now)));
    deliver(gw.tick(now));
    (void)gw.take_health();
    (void)gw.take_state();
  }
  std::vector<double> load;
  for (std::size_t i = 0; i < names.size(); ++i) load.push_back(gw.bus_load_percent(i));
  return load;
}

std::string building(const std::string& name) {
  const char* src = std::getenv("HIL_SOURCE_DIR");
  return std::string(src ? src : ".") + "/deploy/buildings/" + name;
}

TEST(TowerCan, ShippedTowersLoadAndStayAtMostHalfLoaded) {
  for (int n : {12, 24, 48}) {
    SCOPED_TRACE(n);
    const CanConfig config = load_can_config(building("tower-" + std::to_string(n) + ".toml"));
    EXPECT_EQ(config.validate(), "");
    const auto size = hil::model::tower_size([&] { hil::model::TowerOptions o; o.storeys = n; return o; }());
    EXPECT_EQ(static_cast<int>(config.cylinders.size()), size.actuators);
    EXPECT_EQ(static_cast<int>(config.interfaces().size()), size.interfaces);
    // As many interfaces as the load needs, not more: one fewer would put more than 19 on one.
    EXPECT_GT(size.actuators, (size.interfaces - 1) * hil::model::kTowerCylindersPerInterface);
    const auto load = measured_bus_load(config, 2.0);
    for (std::size_t i = 0; i < load.size(); ++i) {
      EXPECT_GT(load[i], 30.0) << config.interfaces()[i];  // it was measured (13+ cylinders on each)
      EXPECT_LE(load[i], 50.0) << config.interfaces()[i];
    }
  }
}

TEST(TowerCan, DefaultGroupIsTheLargestThatFitsHalfTheBus) {
  // One tower, one bus of k cylinders: k = 19 fits under 50 %, 20 does not; the paper's 28 load it to ~72 %.
  auto one_bus_load = [](int cylinders) {
    CanConfig c;
    c.source = "test";
    for (int i = 0; i < cylinders; ++i) {
      CylinderSpec s;
      s.name = std::string("A").append(std::to_string(i + 1));
      s.interface = "vcan0";
      s.node_id = i + 1;
      s.dynamics.force_max_N = 100e3;
      c.cylinders.push_back(s);
    }
    return measured_bus_load(c, 2.0).at(0);
  };
  const int k = hil::model::kTowerCylindersPerInterface;
  EXPECT_LE(one_bus_load(k), 50.0);
  EXPECT_GT(one_bus_load(k + 1), 50.0);
  const auto paper = measured_bus_load(load_can_config(hil::test::paper_building()), 2.0);
  ASSERT_EQ(paper.size(), 1u);
  EXPECT_NEAR(paper[0], 72.5, 1.0);  // docs/actuator_gw.md, "Bus load": 70.7 % + 1.8 % heartbeats
}

}  // namespace
