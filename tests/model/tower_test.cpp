// The tower generator (model/tower.hpp): its output parses and assembles like any building file; the 6-storey
// tower is the paper's model; DOF, element, actuator and sensor counts per storey; the CAN assignment; bad
// options; the shipped deploy/buildings/tower-*.toml are what the generator writes today.
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "model/building.hpp"
#include "model/reduction.hpp"
#include "model/tower.hpp"
#include "tests/model/test_paths.hpp"

namespace {

using hil::model::TowerOptions;

hil::model::Building parse(const TowerOptions& o) {
  return hil::model::parse_building_string(hil::model::generate_tower_toml(o), "<tower>");
}

TowerOptions storeys(int n) {
  TowerOptions o;
  o.storeys = n;
  return o;
}

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(Tower, SixStoreysIsThePaperTower) {
  const auto paper_b = hil::model::parse_building_file(hil::test::paper_building());
  const auto paper = hil::model::assemble_model(paper_b);
  TowerOptions o = storeys(6);
  const auto b = parse(o);
  const auto m = hil::model::assemble_model(b);
  ASSERT_EQ(m.n_dof(), 152);
  EXPECT_EQ(b.nodes.size(), paper_b.nodes.size());
  EXPECT_EQ(b.elements.size(), paper_b.elements.size());
  // Same order and values: the matrices are bit-identical (the same assembly of the same numbers).
  EXPECT_EQ(m.M, paper.M);
  EXPECT_EQ(m.K, paper.K);
  EXPECT_EQ(m.D, paper.D);
  EXPECT_EQ(m.Fu, paper.Fu);
  EXPECT_EQ(m.C, paper.C);
  EXPECT_EQ(m.x0, paper.x0);
  EXPECT_EQ(m.u_max, paper.u_max);
  EXPECT_EQ(m.mass_kg, paper.mass_kg);
  ASSERT_EQ(m.sensors.size(), paper.sensors.size());
  for (size_t i = 0; i < m.sensors.size(); ++i) EXPECT_EQ(m.sensors[i].name, paper.sensors[i].name);
  for (size_t i = 0; i < m.actuators.size(); ++i) EXPECT_EQ(m.actuators[i].name, paper.actuators[i].name);
  EXPECT_EQ(b.reduction.max_frequency_hz, paper_b.reduction.max_frequency_hz);
  EXPECT_EQ(b.reduction.static_correction, paper_b.reduction.static_correction);
  const Eigen::VectorXd f = hil::model::natural_frequencies_hz(m, 10), fp = hil::model::natural_frequencies_hz(paper, 10);
  EXPECT_LE(((f - fp).array().abs() / fp.array()).maxCoeff(), 1e-9);
  // The paper file's one bus: all 28 on vcan0 with ids 1..28 when one interface may take them.
  o.cylinders_per_interface = 28;
  const auto one_bus = parse(o);
  for (size_t i = 0; i < one_bus.actuators.size(); ++i) {
    EXPECT_EQ(one_bus.actuators[i].can_interface, paper_b.actuators[i].can_interface);
    EXPECT_EQ(one_bus.actuators[i].can_node_id, paper_b.actuators[i].can_node_id);
  }
}

TEST(Tower, CountsPerStorey) {
  // Ground: 4 nodes with (rx, ry); every level above: 4 nodes x 6. Elements per full module: 12 columns,
  // 12 floor bars, 6 plan diagonals, 8 facade diagonals. Paper layout: 12 columns + 8 diagonals per module.
  for (int n : {1, 2, 3, 4, 5, 9}) {
    SCOPED_TRACE(n);
    const auto b = parse(storeys(n));
    const auto m = hil::model::assemble_model(b);
    const int modules = (n + 2) / 3;
    EXPECT_EQ(m.n_dof(), 8 + 24 * n);
    EXPECT_EQ(static_cast<int>(b.nodes.size()), 4 * (n + 1));
    EXPECT_EQ(static_cast<int>(b.elements.size()), 4 * n + 4 * n + 2 * n + 8 * modules);
    EXPECT_EQ(m.n_inputs(), 4 * std::min(n, 3) + 8 * modules);
    EXPECT_EQ(m.n_sensors(), 2 * m.n_inputs() + 2 * (n / 2 + (n % 2) + 1) + 4 * modules);
    const auto size = hil::model::tower_size(storeys(n));
    EXPECT_EQ(size.dofs, m.n_dof());
    EXPECT_EQ(size.actuators, m.n_inputs());
    EXPECT_EQ(size.sensors, m.n_sensors());
    EXPECT_EQ(size.elements, static_cast<int>(b.elements.size()));
    EXPECT_EQ(size.nodes, static_cast<int>(b.nodes.size()));
    EXPECT_GT(hil::model::hamiltonian(m, m.x0), 0.0);
    EXPECT_EQ(hil::model::dofs_at_top_level(m).size(), 24u);
  }
}

TEST(Tower, LayoutsAndBays) {
  TowerOptions o = storeys(3);
  o.layout = hil::model::TowerActuatorLayout::kDiagonals;
  EXPECT_EQ(hil::model::assemble_model(parse(o)).n_inputs(), 8);
  o.storeys = 6;
  o.layout = hil::model::TowerActuatorLayout::kAll;
  const auto all = parse(o);
  EXPECT_EQ(all.actuators.size(), 24u + 16u);
  for (const auto& a : all.actuators) {
    const std::string& g = all.elements[static_cast<size_t>(a.element)].group;
    EXPECT_TRUE(g == "column" || g == "facade_diagonal") << g;
  }
  // 2 x 3 bays: 12 grid nodes per level, 10 on the perimeter; floor bars on every grid line.
  o = storeys(3);
  o.bays_x = 2;
  o.bays_y = 3;
  o.plan_x_m = 9.5;
  o.plan_y_m = 12.0;
  const auto b = parse(o);
  const auto m = hil::model::assemble_model(b);
  EXPECT_EQ(b.nodes.size(), 12u * 4u);
  EXPECT_EQ(m.n_dof(), 12 * 2 + 12 * 6 * 3);
  std::map<std::string, int> groups;
  for (const auto& e : b.elements) ++groups[e.group];
  EXPECT_EQ(groups["column"], 12 * 3);
  EXPECT_EQ(groups["floor_bar"], 3 * (2 * 4 + 3 * 3));   // x-lines 4 x 2 bays, y-lines 3 x 3 bays
  EXPECT_EQ(groups["plan_diagonal"], 3 * 2 * 6);
  EXPECT_EQ(groups["facade_diagonal"], 2 * 10);
  EXPECT_EQ(m.n_inputs(), 12 * 3 + 20);
  double xmax = 0, ymax = 0;
  for (const auto& p : b.nodes) xmax = std::max(xmax, p.x()), ymax = std::max(ymax, p.y());
  EXPECT_EQ(xmax, 9.5);
  EXPECT_EQ(ymax, 12.0);
}

TEST(Tower, CanInterfacesInBalancedGroups) {
  TowerOptions o = storeys(12);  // 12 + 32 = 44 cylinders: 3 interfaces of 15, 15, 14
  const auto b = parse(o);
  ASSERT_EQ(b.actuators.size(), 44u);
  std::map<std::string, std::set<int>> ids;
  std::string previous;
  std::vector<std::string> order;
  for (const auto& a : b.actuators) {
    EXPECT_TRUE(ids[a.can_interface].insert(a.can_node_id).second) << a.name;
    if (a.can_interface != previous) order.push_back(a.can_interface);
    previous = a.can_interface;
  }
  EXPECT_EQ(order, (std::vector<std::string>{"vcan0", "vcan1", "vcan2"}));  // consecutive groups
  EXPECT_EQ(ids["vcan0"].size(), 15u);
  EXPECT_EQ(ids["vcan1"].size(), 15u);
  EXPECT_EQ(ids["vcan2"].size(), 14u);
  for (const auto& [iface, s] : ids) {
    EXPECT_EQ(*s.begin(), 1) << iface;
    EXPECT_EQ(*s.rbegin(), static_cast<int>(s.size())) << iface;
  }
  o.cylinders_per_interface = 44;
  o.can_interface_prefix = "can";
  for (const auto& a : parse(o).actuators) EXPECT_EQ(a.can_interface, "can0");
  EXPECT_EQ(hil::model::tower_size(o).interfaces, 1);
}

void expect_error(const TowerOptions& o, const std::string& fragment) {
  try {
    (void)hil::model::generate_tower_toml(o);
    ADD_FAILURE() << "no error for " << fragment;
  } catch (const hil::model::TowerError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(Tower, BadOptionsAreClearErrors) {
  expect_error(storeys(0), "storeys must be at least 1 (got 0)");
  expect_error(storeys(-3), "storeys must be at least 1 (got -3)");
  TowerOptions o;
  o.bays_x = 0;
  expect_error(o, "bays must be at least 1");
  o = {};
  o.plan_y_m = 0.0;
  expect_error(o, "plan size must be > 0 m");
  o = {};
  o.cylinders_per_interface = 128;
  expect_error(o, "cylinders per interface must be 1..127");
  o = {};
  o.module_storeys = 0;
  expect_error(o, "module storeys must be at least 1");
  o = {};
  o.force_max_N = -1.0;
  expect_error(o, "force limit must be > 0 N");
  try {
    (void)hil::model::tower_layout_from_name("columns");
    ADD_FAILURE() << "unknown layout accepted";
  } catch (const hil::model::TowerError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown actuator layout 'columns' (known: paper, diagonals, all)"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(hil::model::tower_layout_from_name("diagonals"), hil::model::TowerActuatorLayout::kDiagonals);
}

// The shipped towers are the generator's output for their options (their header names the command), so a
// change of the generator that changes them fails here until they are regenerated.
TEST(Tower, ShippedTowersAreTheGeneratorsOutput) {
  const char* src = std::getenv("HIL_SOURCE_DIR");
  const std::string dir = std::string(src ? src : ".") + "/deploy/buildings/";
  for (int n : {12, 24, 48}) {
    SCOPED_TRACE(n);
    const std::string name = "tower-" + std::to_string(n) + ".toml";
    TowerOptions o = storeys(n);
    o.command_line = "hil-model tower --storeys " + std::to_string(n) + " -o deploy/buildings/" + name;
    const std::string shipped = read(dir + name);
    ASSERT_FALSE(shipped.empty()) << dir + name;
    EXPECT_EQ(shipped, hil::model::generate_tower_toml(o)) << "regenerate with: " << o.command_line;
    const auto b = hil::model::parse_building_string(shipped, name);
    EXPECT_EQ(static_cast<int>(b.nodes.size()), 4 * (n + 1));
    // The 12-storey one assembles here (the taller ones take seconds under ASan: bench_scaling assembles them).
    if (n == 12) {
      EXPECT_EQ(hil::model::assemble_model(b).n_dof(), 8 + 24 * n);
    }
  }
}

}  // namespace
