// The building file parser and the FEM assembly, on the paper's tower and on small hand-checkable cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <random>

#include "model/building.hpp"
#include "model/fem_elements.hpp"
#include "tests/model/test_paths.hpp"

namespace {

using namespace hil::model;

constexpr double kPaperInitialEnergy_J = 13906.0;  // the paper's tables
constexpr double kEnergyTolerance = 1e-3;          // 0.1 %

const PhModel& paper() {
  static const PhModel m = load_model(hil::test::paper_building());
  return m;
}

TEST(PaperTower, SizesMatchThePaper) {
  const Building b = parse_building_file(hil::test::paper_building());
  EXPECT_EQ(b.nodes.size(), 28u);
  EXPECT_EQ(b.elements.size(), 76u);
  int beams = 0;
  for (const auto& e : b.elements) beams += e.type == ElementType::kBeam;
  EXPECT_EQ(beams, 24);
  const PhModel& m = paper();
  EXPECT_EQ(m.n_dof(), 152);
  EXPECT_EQ(m.n_state(), 304);
  EXPECT_EQ(m.n_inputs(), 28);
  EXPECT_EQ(m.u_max.size(), 28);
  EXPECT_DOUBLE_EQ(m.u_max.minCoeff(), 100e3);
  EXPECT_DOUBLE_EQ(m.u_max.maxCoeff(), 100e3);
  EXPECT_EQ(static_cast<int>(m.sensors.size()), m.n_sensors());
  EXPECT_EQ(m.C.cols(), 304);
}

TEST(PaperTower, DofOrderIsPhFems) {
  const PhModel& m = paper();
  // Ground nodes 1..4 (indices 0..3): rx, ry only; then nodes 5..28 with all six components.
  for (int g = 0; g < 4; ++g) {
    EXPECT_EQ(m.dofs[2 * g].node, g);
    EXPECT_EQ(m.dofs[2 * g].component, 3);
    EXPECT_EQ(m.dofs[2 * g + 1].component, 4);
  }
  for (int nd = 4; nd < 28; ++nd)
    for (int c = 0; c < 6; ++c) {
      const int k = 8 + 6 * (nd - 4) + c;
      EXPECT_EQ(m.dofs[k].node, nd);
      EXPECT_EQ(m.dofs[k].component, c);
      EXPECT_EQ(dof_index(m, nd, c), k);
    }
  EXPECT_EQ(dof_index(m, 0, 0), -1);  // ground ux is fixed
}

TEST(PaperTower, InitialEnergyMatchesThePaper) {
  const PhModel& m = paper();
  const double H0 = hamiltonian(m, m.x0);
  EXPECT_NEAR(H0, kPaperInitialEnergy_J, kEnergyTolerance * kPaperInitialEnergy_J) << "H0 = " << H0;
  EXPECT_EQ(m.x0.head(m.n_dof()).norm(), 0.0);  // at rest
  // A static deflection: K q0 = f, the +x wind loads; the roof moves in +x.
  const Eigen::VectorXd q0 = m.x0.tail(m.n_dof());
  EXPECT_GT(q0(dof_index(m, 24, 0)), 0.0);
  // H0 = 1/2 f^T q0 = 1/2 sum_i (i/6 100 kN) (ux(4i+1) + ux(4i+4)).
  double work = 0.0;
  for (int i = 1; i <= 6; ++i) work += i / 6.0 * 100e3 * (q0(dof_index(m, 4 * i, 0)) + q0(dof_index(m, 4 * i + 3, 0)));
  EXPECT_NEAR(0.5 * work, H0, 1e-9 * H0);
}

TEST(PaperTower, MassMatrixCarriesTheStructuralMass) {
  const PhModel& m = paper();
  const Building b = parse_building_file(hil::test::paper_building());
  EXPECT_NEAR(m.mass_kg, total_mass_kg(b), 1e-9);
  // A rigid vertical translation of the free nodes: the kinetic mass of everything but what the supports hold.
  // Each node above ground moves; ground nodes do not (uz fixed). Beams: rho A L consistent (sum = rho A L for
  // a rigid motion); columns on the ground carry 1/2 of their mass at the ground node, links none vertically
  // from the ground. So r^T M r = total mass - 1/2 mass of the ground columns - the facade diagonals' ground
  // share (their axial mass along e, projected twice on z).
  Eigen::VectorXd r = Eigen::VectorXd::Zero(m.n_dof());
  for (int k = 0; k < m.n_dof(); ++k)
    if (m.dofs[k].component == 2) r(k) = 1.0;
  double expected = 0.0;
  for (const Element& e : b.elements) {
    const Eigen::Vector3d d = b.nodes[e.node_b] - b.nodes[e.node_a];
    const double L = d.norm(), ez = d.z() / L;
    const double rhoAL = b.materials[e.material].density_kg_m3 * b.sections[e.section].A_m2 * L;
    const bool a_free = b.nodes[e.node_a].z() > 0.0, b_free = b.nodes[e.node_b].z() > 0.0;
    const double share = a_free && b_free ? 1.0 : (a_free || b_free ? 2.0 / 6.0 : 0.0);  // [2 1; 1 2]/6 blocks
    if (e.type == ElementType::kBeam) {
      expected += a_free && b_free ? rhoAL : rhoAL / 3.0;  // axial mass rho A L/6 [2 1; 1 2]
    } else {
      expected += share * rhoAL * ez * ez;
    }
  }
  EXPECT_NEAR(r.dot(m.M * r), expected, 1e-9 * expected);
}

TEST(PaperTower, MatricesAreAdmissible) {
  const PhModel& m = paper();
  EXPECT_LT((m.M - m.M.transpose()).norm(), 1e-12 * m.M.norm());
  EXPECT_LT((m.K - m.K.transpose()).norm(), 1e-12 * m.K.norm());
  EXPECT_TRUE(Eigen::LLT<Eigen::MatrixXd>(m.M).info() == Eigen::Success);
  EXPECT_TRUE(Eigen::LLT<Eigen::MatrixXd>(m.K).info() == Eigen::Success);  // supported: no rigid-body mode
  EXPECT_LT((m.D - (0.05 * m.M + 0.005 * m.K)).norm(), 1e-12 * m.D.norm());
  EXPECT_LT((m.J + m.J.transpose()).norm(), 1e-15);
}

TEST(PaperTower, ActuatorColumnsAreUnitElongations) {
  const PhModel& m = paper();
  for (int j = 0; j < m.n_inputs(); ++j) {
    const ActuatorInfo& a = m.actuators[j];
    const Eigen::Vector3d e = (m.nodes[a.node_b] - m.nodes[a.node_a]).normalized();
    for (int c = 0; c < 3; ++c) {
      const int ia = dof_index(m, a.node_a, c), ib = dof_index(m, a.node_b, c);
      if (ia >= 0) {
        EXPECT_DOUBLE_EQ(m.Fu(ia, j), -e(c));
      }
      if (ib >= 0) {
        EXPECT_DOUBLE_EQ(m.Fu(ib, j), e(c));
      }
    }
    EXPECT_GE(a.can_node_id, 1);
    EXPECT_LE(a.can_node_id, 127);
  }
  // The first 12 are the columns of storeys 1-3, the other 16 the facade diagonals.
  for (int j = 0; j < 12; ++j) EXPECT_NEAR(std::abs(m.nodes[m.actuators[j].node_b].z() - m.nodes[m.actuators[j].node_a].z()), 3.0, 1e-12);
  for (int j = 12; j < 28; ++j)
    EXPECT_NEAR((m.nodes[m.actuators[j].node_b] - m.nodes[m.actuators[j].node_a]).norm(), 10.1766, 1e-4);
}

TEST(PaperTower, SensorsAreLinearInTheState) {
  const PhModel& m = paper();
  std::mt19937 rng(3);
  std::normal_distribution<double> N(0.0, 1e-3);
  Eigen::VectorXd x(m.n_state());
  for (int i = 0; i < x.size(); ++i) x(i) = N(rng);
  const Eigen::VectorXd q = x.tail(m.n_dof());
  const Eigen::VectorXd qdot = m.M.llt().solve(x.head(m.n_dof()));
  const Eigen::VectorXd y = m.C * x;
  const Eigen::VectorXd stroke = m.Fu.transpose() * q, rate = m.Fu.transpose() * qdot;
  for (int i = 0; i < m.n_sensors(); ++i) {
    const SensorInfo& s = m.sensors[i];
    switch (s.kind) {
      case SensorKind::kStroke: EXPECT_NEAR(y(i), stroke(s.actuator), 1e-15); break;
      case SensorKind::kStrokeRate: EXPECT_NEAR(y(i), rate(s.actuator), 1e-9 * std::abs(rate(s.actuator)) + 1e-15); break;
      case SensorKind::kDisplacement: EXPECT_EQ(y(i), q(dof_index(m, s.node, s.component))); break;
      case SensorKind::kVelocity: EXPECT_NEAR(y(i), qdot(dof_index(m, s.node, s.component)), 1e-9); break;
      case SensorKind::kStrain: EXPECT_GT(s.element, -1); break;
    }
    EXPECT_GT(s.noise_std, 0.0) << s.name;
  }
  // Strain of a column of storey 1 = elongation / 3 m = stroke of its actuator (A01..A04 host elements 1..4) / 3.
  int checked = 0;
  for (int i = 0; i < m.n_sensors(); ++i) {
    const SensorInfo& s = m.sensors[i];
    if (s.kind != SensorKind::kStrain || s.element > 3) continue;
    EXPECT_NEAR(y(i), stroke(s.element) / 3.0, 1e-15);
    ++checked;
  }
  EXPECT_EQ(checked, 4);
}

TEST(PaperTower, TopLevelDofsAreTheRoof) {
  const PhModel& m = paper();
  const std::vector<int> top = dofs_at_top_level(m);
  ASSERT_EQ(top.size(), 24u);
  for (int k : top) {
    EXPECT_GE(m.dofs[k].node, 24);
    EXPECT_NEAR(m.nodes[m.dofs[k].node].z(), 18.0, 1e-12);
  }
  EXPECT_EQ(dofs_at_level(m, 0.0).size(), 8u);
}

// The discrete energy balance of the implicit midpoint rule (issue 3) on the paper tower:
//   H(x_{k+1}) - H(x_k) = h (u_k^T y_{k+1/2} - |R^1/2 Q x_{k+1/2}|^2)
// over 300 steps with random admissible inputs |u| <= u_max, to relative 1e-12.
// assemble_element_subset: every element gives the model's own M and K (as assemble_model sums them), none
// gives zero, and a subset is the part of the structure it names (the roof's elements carry part of the mass).
TEST(PaperTower, ElementSubsetAssemblesLikeTheModel) {
  const Building b = parse_building_file(hil::test::paper_building());
  const PhModel& m = paper();
  const auto all = assemble_element_subset(b, m, [](const Element&) { return true; });
  EXPECT_EQ(all.elements, 76);
  EXPECT_LE((all.M - m.M).norm(), 1e-12 * m.M.norm());
  EXPECT_LE((all.K - m.K).norm(), 1e-12 * m.K.norm());
  const auto none = assemble_element_subset(b, m, [](const Element&) { return false; });
  EXPECT_EQ(none.elements, 0);
  EXPECT_EQ(none.M.rows(), m.n_dof());
  EXPECT_DOUBLE_EQ(none.K.norm(), 0.0);
  double z_top = 0.0;
  for (const auto& x : b.nodes) z_top = std::max(z_top, x.z());
  const auto roof = assemble_element_subset(b, m, [&](const Element& e) {
    return b.nodes[static_cast<std::size_t>(e.node_a)].z() > z_top - 1e-6 &&
           b.nodes[static_cast<std::size_t>(e.node_b)].z() > z_top - 1e-6;
  });
  EXPECT_GT(roof.elements, 0);
  EXPECT_LT(roof.elements, 76);
  EXPECT_GT(roof.M.trace(), 0.0);
  EXPECT_LT(roof.M.trace(), m.M.trace());
}

TEST(PaperTower, MidpointDiscreteEnergyBalance) {
  const PhModel& m = paper();
  constexpr int kSteps = 300;
  constexpr double kHorizon_s = 1.0;
  constexpr double kRelTol = 1e-12;
  const double h = kHorizon_s / kSteps;
  const MidpointDiscretisation d = discretise_midpoint(m, h);
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  Eigen::VectorXd x = m.x0;
  double worst = 0.0, supplied = 0.0, dissipated = 0.0;
  const double H0 = hamiltonian(m, x);
  for (int k = 0; k < kSteps; ++k) {
    Eigen::VectorXd u(m.n_inputs());
    for (int i = 0; i < u.size(); ++i) u(i) = U(rng) * m.u_max(i);
    const Eigen::VectorXd x1 = d.step(x, u);
    const StepEnergy e = midpoint_step_energy(m, h, x, x1, u);
    const double lhs = hamiltonian(m, x1) - hamiltonian(m, x);
    const double scale = std::max({hamiltonian(m, x), hamiltonian(m, x1), std::abs(e.supplied_J), e.dissipated_J});
    worst = std::max(worst, std::abs(lhs - (e.supplied_J - e.dissipated_J)) / scale);
    supplied += e.supplied_J;
    dissipated += e.dissipated_J;
    x = x1;
  }
  EXPECT_LT(worst, kRelTol);
  RecordProperty("worst_relative_residual", std::to_string(worst));
  std::cout << "worst relative energy-balance residual over " << kSteps << " steps: " << worst << "\n";
  EXPECT_NEAR(hamiltonian(m, x) - H0, supplied - dissipated, kRelTol * kSteps * std::max(H0, supplied));
  EXPECT_GT(dissipated, 0.0);
}

TEST(FemElements, BeamHasSixRigidBodyModesAndMatchesTheMd) {
  const Eigen::Vector3d a(0.3, -0.2, 1.0), b(2.0, 1.5, 4.0);
  const double E = 210e9, G = E / 2.6, rho = 7850, A = 0.0116, Iy = 1.62787e-4, Iz = 2e-4, It = 7.3167e-3;
  const fem::ElementMatrices g = fem::beam_global(a, b, Eigen::Vector3d::Zero(), E, G, rho, A, Iy, Iz, It);
  // Rigid translations and rotations: K r = 0.
  for (int c = 0; c < 3; ++c) {
    Eigen::VectorXd t = Eigen::VectorXd::Zero(12);
    t(c) = t(6 + c) = 1.0;
    EXPECT_LT((g.K * t).norm(), 1e-6 * g.K.norm());
    // a rigid translation carries the full mass rho A L
    EXPECT_NEAR(t.dot(g.M * t), rho * A * (b - a).norm(), 1e-9 * rho * A);
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    w(c) = 1.0;
    Eigen::VectorXd r = Eigen::VectorXd::Zero(12);
    r.segment<3>(0) = w.cross(a);
    r.segment<3>(3) = w;
    r.segment<3>(6) = w.cross(b);
    r.segment<3>(9) = w;
    EXPECT_LT((g.K * r).norm(), 1e-6 * g.K.norm() * b.norm());
  }
  // Local matrices: axial EA/L, torsion G It/L, polar inertia rho (Iy + Iz) L/6 [2 1; 1 2], no rotary
  // inertia in bending (the Hermite mass has 4 L^2 rho A L/420 at the rotations).
  const double L = 3.0;
  const fem::ElementMatrices l = fem::beam_local(L, E, G, rho, A, Iy, Iz, It);
  EXPECT_DOUBLE_EQ(l.K(0, 0), E * A / L);
  EXPECT_DOUBLE_EQ(l.K(3, 9), -G * It / L);
  EXPECT_DOUBLE_EQ(l.M(3, 3), rho * (Iy + Iz) * L / 3.0);
  EXPECT_DOUBLE_EQ(l.M(3, 9), rho * (Iy + Iz) * L / 6.0);
  EXPECT_DOUBLE_EQ(l.K(1, 1), 12 * E * Iz / (L * L * L));
  EXPECT_DOUBLE_EQ(l.K(2, 2), 12 * E * Iy / (L * L * L));
  EXPECT_DOUBLE_EQ(l.K(2, 4), -6 * E * Iy / (L * L));
  EXPECT_DOUBLE_EQ(l.K(1, 5), 6 * E * Iz / (L * L));
  EXPECT_DOUBLE_EQ(l.M(5, 5), rho * A * L / 420.0 * 4 * L * L);
  EXPECT_DOUBLE_EQ(l.M(1, 1), rho * A * L * 156.0 / 420.0);
}

TEST(FemElements, LinkHasAxialStiffnessAndMassOnly) {
  const Eigen::Vector3d a(0, 0, 0), b(4.75, 0, 9.0);
  const double E = 210e9, rho = 7850, A = 1.8e-3, L = b.norm();
  const fem::ElementMatrices g = fem::link_global(a, b, E, rho, A);
  const Eigen::Vector3d e = b / L;
  Eigen::VectorXd stretch(6);
  stretch << -e / 2, e / 2;  // elongation 1
  EXPECT_NEAR(stretch.dot(g.K * stretch), E * A / L, 1e-6 * E * A / L);
  Eigen::Vector3d perp = e.cross(Eigen::Vector3d::UnitY()).normalized();
  Eigen::VectorXd transverse(6);
  transverse << perp, perp;
  EXPECT_LT((g.K * transverse).norm(), 1e-6);
  EXPECT_LT((g.M * transverse).norm(), 1e-12);  // no transverse inertia
  Eigen::VectorXd along(6);
  along << e, e;
  EXPECT_NEAR(along.dot(g.M * along), rho * A * L, 1e-9);
}

// A two-node cantilever for parser tests.
std::string small_building(const std::string& extra = "", const std::string& element_line = "") {
  return std::string(
             "building = { name = \"cantilever\" }\n"                                            // 1
             "material = [ { name = \"steel\", E_Pa = 210e9, poisson = 0.3, density_kg_m3 = 7850.0 } ]\n"  // 2
             "section = [ { name = \"s\", A_m2 = 0.01, Iy_m4 = 1e-4, Iz_m4 = 1e-4, It_m4 = 2e-4 } ]\n"     // 3
             "node = [\n"                                                                        // 4
             "  { id = 1, xyz_m = [0.0, 0.0, 0.0] },\n"                                          // 5
             "  { id = 2, xyz_m = [0.0, 0.0, 3.0] },\n"                                          // 6
             "]\n"                                                                               // 7
             "support = [ { node = 1, fixed = [\"ux\", \"uy\", \"uz\", \"rx\", \"ry\", \"rz\"] } ]\n"  // 8
             "element = [\n"                                                                     // 9
             ) +
         (element_line.empty() ? "  { id = 1, type = \"beam\", nodes = [1, 2], material = \"steel\", section = \"s\" },\n"
                               : element_line) +                                                 // 10
         "]\n"                                                                                   // 11
         "actuator = [ { name = \"A1\", element = 1, force_max_N = 1e4, can_interface = \"vcan0\", can_node_id = 1 } ]\n"  // 12
         + extra;
}

TEST(BuildingParser, SmallCantilever) {
  const PhModel m = assemble_model(parse_building_string(small_building()));
  EXPECT_EQ(m.n_dof(), 6);
  EXPECT_EQ(m.n_inputs(), 1);
  // Tip stiffness 3 E I / L^3 against a lateral load.
  const double k_tip = 3 * 210e9 * 1e-4 / 27.0;
  Eigen::VectorXd f = Eigen::VectorXd::Zero(6);
  f(0) = 1000.0;
  const Eigen::VectorXd x = static_deflection_state(m, f);
  EXPECT_NEAR(x(6 + 0), 1000.0 / k_tip, 1e-12);
}

void expect_error(const std::string& text, const std::string& key, int line, const std::string& fragment) {
  try {
    parse_building_string(text, "test.toml");
    FAIL() << "no error for key " << key;
  } catch (const BuildingError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.toml"), std::string::npos) << e.what();
  }
}

TEST(BuildingParser, ErrorsNameKeyAndLine) {
  expect_error(small_building("", "  { id = 1, type = \"beam\", nodes = [1, 9], material = \"steel\", section = \"s\" },\n"),
               "element[0].nodes", 10, "node 9 is not in the node list");
  expect_error(small_building("", "  { id = 1, type = \"truss\", nodes = [1, 2], material = \"steel\", section = \"s\" },\n"),
               "element[0].type", 10, "use \"beam\" or \"link\"");
  expect_error(small_building("", "  { id = 1, type = \"beam\", nodes = [1, 2], material = \"wood\", section = \"s\" },\n"),
               "element[0].material", 10, "unknown material 'wood'");
  expect_error(small_building("", "  { id = 1, type = \"beam\", nodes = [1, 1], material = \"steel\", section = \"s\" },\n"),
               "element[0].nodes", 10, "zero length");
  expect_error(small_building("", "  { id = 1, type = \"beam\", nodes = [1, 2], material = \"steel\", section = \"s\", colour = 1 },\n"),
               "element[0].colour", 10, "unknown key");
  expect_error(small_building("sensor = [ { name = \"x\", kind = \"laser\", node = 2, component = \"ux\", noise_std = 1e-4 } ]\n"),
               "sensor[0].kind", 13, "unknown sensor kind");
  expect_error(small_building("sensor = [ { name = \"x\", kind = \"stroke\", actuator = \"A7\", noise_std = 1e-4 } ]\n"),
               "sensor[0].actuator", 13, "unknown actuator 'A7'");
  expect_error(small_building("sensor = [ { name = \"x\", kind = \"strain\", element = 1, noise_std = -1.0 } ]\n"),
               "sensor[0].noise_std", 13, "must not be negative");
  expect_error(small_building("[initial_condition]\nkind = \"static_load\"\nload = [ { node = 3, force_N = [1.0, 0.0, 0.0] } ]\n"),
               "initial_condition.load[0].node", 15, "node 3 is not in the node list");
  expect_error(small_building("[initial_condition]\nkind = \"static_load\"\nload = [ { node = 2, force_N = [1.0, 0.0] } ]\n"),
               "initial_condition.load[0].force_N", 15, "must have 3 entries");
  // TOML syntax errors carry the line too.
  expect_error(small_building("[reduction]\nn_modes = = 3\n"), "", 14, "TOML syntax error");
  // A missing top-level key.
  expect_error("building = { name = \"x\" }\n", "material", 1, "missing array");
}

// Optional cylinder dynamics per actuator (for cylinder_sim): parsed when given, unset otherwise, checked.
TEST(BuildingParser, ActuatorCylinderDynamicsKeys) {
  const std::string plain = "can_interface = \"vcan0\", can_node_id = 1 }";
  std::string text = small_building();
  ASSERT_NE(text.find(plain), std::string::npos);
  const Building b0 = parse_building_string(text);
  EXPECT_FALSE(b0.actuators[0].time_constant_s.has_value());
  EXPECT_FALSE(b0.actuators[0].rate_limit_N_per_s.has_value());
  const auto with = [&](const std::string& extra) {
    std::string t = text;
    t.replace(t.find(plain), plain.size(), "can_interface = \"vcan0\", can_node_id = 1, " + extra + " }");
    return t;
  };
  const Building b = parse_building_string(with("time_constant_s = 0.02, rate_limit_N_per_s = 5e6"));
  EXPECT_DOUBLE_EQ(b.actuators[0].time_constant_s.value(), 0.02);
  EXPECT_DOUBLE_EQ(b.actuators[0].rate_limit_N_per_s.value(), 5e6);
  expect_error(with("time_constant_s = -0.01"), "actuator[0].time_constant_s", 12, "finite value >= 0");
  expect_error(with("rate_limit_N_per_s = 0"), "actuator[0].rate_limit_N_per_s", 12, "must be positive");
}

TEST(BuildingParser, SensorOnAFixedDofIsRejected) {
  const Building b = parse_building_string(
      small_building("sensor = [ { name = \"x\", kind = \"displacement\", node = 1, component = \"ux\", noise_std = 1e-4 } ]\n"),
      "test.toml");
  try {
    assemble_model(b);
    FAIL();
  } catch (const BuildingError& e) {
    EXPECT_EQ(e.key(), "sensor[0]");
    EXPECT_EQ(e.line(), 13) << e.what();
    EXPECT_NE(std::string(e.what()).find("fixed"), std::string::npos);
  }
}

TEST(BuildingParser, StaticLoadOnAMechanismNamesTheInitialCondition) {
  // Only the translations of the base are fixed: the beam can rotate rigidly about node 1 (a mechanism),
  // so K is singular and no static deflection exists.
  std::string text = small_building("[initial_condition]\nkind = \"static_load\"\nload = [ { node = 2, force_N = [1.0, 0.0, 0.0] } ]\n");
  const std::string all = "fixed = [\"ux\", \"uy\", \"uz\", \"rx\", \"ry\", \"rz\"]";
  text.replace(text.find(all), all.size(), "fixed = [\"ux\", \"uy\", \"uz\"]");
  const Building b = parse_building_string(text, "test.toml");
  try {
    assemble_model(b);
    FAIL();
  } catch (const BuildingError& e) {
    EXPECT_EQ(e.key(), "initial_condition");
    EXPECT_EQ(e.line(), 14) << e.what();
    EXPECT_NE(std::string(e.what()).find("singular"), std::string::npos) << e.what();
  }
}

TEST(BuildingParser, UnconnectedNodeAndMasslessDofAreRejected) {
  // A third node that no element uses.
  std::string text = small_building();
  text.replace(text.find("]\nsupport"), 1, "  { id = 3, xyz_m = [1.0, 0.0, 0.0] },\n]");
  expect_error(text, "node[2]", 7, "not connected to any element");
  // A node hanging on a single link: no inertia across the link.
  std::string hanging = small_building();
  hanging.replace(hanging.find("]\nsupport"), 1, "  { id = 3, xyz_m = [1.0, 0.0, 3.0] },\n]");
  const std::string link = "  { id = 2, type = \"link\", nodes = [2, 3], material = \"steel\", section = \"s\" },\n";
  hanging.insert(hanging.find("]\nactuator"), link);
  const Building b = parse_building_string(hanging, "test.toml");
  try {
    assemble_model(b);
    FAIL();
  } catch (const BuildingError& e) {
    EXPECT_NE(std::string(e.what()).find("of node 3 has no mass"), std::string::npos) << e.what();
  }
}

TEST(BuildingParser, GivenStateInitialCondition) {
  const Building b = parse_building_string(small_building(
      "[initial_condition]\nkind = \"state\"\nq_m = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]\nqdot_m_s = [0.0, 0.2, 0.0, 0.0, 0.0, 0.0]\n"));
  const PhModel m = assemble_model(b);
  EXPECT_DOUBLE_EQ(m.x0(6), 0.01);
  EXPECT_NEAR((m.Q.topLeftCorner(6, 6) * m.x0.head(6))(1), 0.2, 1e-12);
  Building bad = b;
  bad.initial.q_m.resize(5);
  bad.initial.qdot_m_s.resize(5);
  EXPECT_THROW(assemble_model(bad), BuildingError);
}

TEST(BuildingParser, EveryShippedBuildingAssembles) {
  const std::filesystem::path dir = std::filesystem::path(hil::test::paper_building()).parent_path();
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    // The generated towers (tower-*.toml, up to 2320 states: seconds under ASan) are checked by tower_test:
    // each is the generator's output, whose small towers assemble there.
    if (entry.path().filename().string().starts_with("tower-")) continue;
    SCOPED_TRACE(entry.path().string());
    const PhModel m = load_model(entry.path().string());
    EXPECT_GT(m.n_dof(), 0);
    EXPECT_EQ(static_cast<int>(m.actuators.size()), m.n_inputs());
    EXPECT_EQ(static_cast<int>(m.sensors.size()), m.n_sensors());
    ++count;
  }
  EXPECT_GE(count, 2);
}

TEST(BuildingParser, ExamplePortalFromTheReadme) {
  const std::filesystem::path dir = std::filesystem::path(hil::test::paper_building()).parent_path();
  const PhModel m = load_model((dir / "example-portal.toml").string());
  EXPECT_EQ(m.n_dof(), 12);  // nodes 3 and 4, six components each
  EXPECT_EQ(m.n_sensors(), 5);
  // Velocity sensor: C x = (M^-1 p)_ux(node 4).
  Eigen::VectorXd x = Eigen::VectorXd::Zero(24);
  const int k = dof_index(m, 3, 0);
  Eigen::VectorXd v = Eigen::VectorXd::Zero(12);
  v(k) = 0.5;
  x.head(12) = m.M * v;
  EXPECT_NEAR((m.C * x)(3), 0.5, 1e-12);
  // The +x load at the top stretches the brace 1 -> 4 (it runs up and to +x): its stroke F_u^T q0 is positive.
  EXPECT_GT((m.C * m.x0)(0), 0.0);
}

TEST(BuildingParser, MissingFileSaysSo) {
  try {
    parse_building_file("/nonexistent/building.toml");
    FAIL();
  } catch (const BuildingError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/building.toml"), std::string::npos);
  }
}

}  // namespace
