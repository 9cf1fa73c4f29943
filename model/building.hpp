#pragma once
// Building files: a 3D frame/truss structure described in TOML, parsed into a Building and assembled into
// the port-Hamiltonian model (model/ph_model.hpp) that plant_sim, the estimator and the MPC all use.
//
//   hil::model::PhModel model = hil::model::load_model("deploy/buildings/paper-6storey.toml");
//
// is all most callers need. The file format is documented, with a full example, in docs/building-format.md,
// "Building file format (TOML)"; deploy/buildings/paper-6storey.toml is the paper's tower.
//
// What assembly produces (n = number of free DOFs, m = actuators, s = sensors):
//   M, K      n x n consistent mass and stiffness of all elements (beam = 3D Euler-Bernoulli frame element
//             with St. Venant torsion G It / L; link = axial bar with axial-only consistent mass),
//   D         Rayleigh damping alpha M + beta K,
//   Fu        n x m, column j = +e at node b's translations and -e at node a's for actuator j acting along
//             its hosting element a -> b (a positive force pushes the nodes apart),
//   J, R, Q, B the pH matrices (make_ph_model), x = (p, q) = (M q', q),
//   C         s x 2n sensor output matrix: every sensor is linear in x (strokes Fu^T q, stroke rates
//             Fu^T M^-1 p, nodal displacements and velocities, element strains),
//   x0        the initial condition (static deflection q0 = K^-1 f with p0 = 0, or a given state),
//   u_max     the actuators' force limits.
//
// DOF order: node by node in the order of the file's node list; within a node (ux, uy, uz, rx, ry, rz),
// skipping the components that are fixed by a support and, for nodes that only links attach to, the
// rotations. For the paper tower this is exactly ph_fem's order: the ground nodes 1..4 come first with their
// free (rx, ry), then nodes 5..28 with all six components. PhModel::dofs labels every DOF.
//
// Errors: every problem in a file throws BuildingError, whose message names the file, the key (for example
// `element[12].nodes`), the line where the file gives one, what is wrong and what to do.

#include <array>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "idl/registry.hpp"
#include "model/ph_model.hpp"

namespace hil::model {

// A problem in a building file (or in a model file imported by model/mat_io.hpp).
class BuildingError : public hil::InputError {  // exit code 2 when it reaches main (idl/registry.hpp)
 public:
  // line = 0 when the position is unknown.
  BuildingError(std::string file, std::string key, int line, const std::string& what);
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  int line() const { return line_; }

 private:
  std::string file_;
  std::string key_;
  int line_ = 0;
};

// Which modes modal reduction keeps (model/reduction.hpp). A building file may state its default in a
// [reduction] table; `hil-model info` reports the size of the model this gives.
struct ReductionOptions {
  // Keep the n_modes lowest modes (0 = no limit by count) ...
  int n_modes = 0;
  // ... or all modes with a natural frequency at most max_frequency_hz (0 = no limit by frequency).
  // With both set, the tighter one wins. With neither set, nothing is truncated.
  double max_frequency_hz = 0.0;
  // Static correction: enrich the kept modes with the static responses K^-1 F_u to unit actuator forces
  // and the initial state's shapes q0 and M^-1 p0, then re-diagonalise (Rayleigh-Ritz). Adds at most
  // m + 2 shapes (each 2 states; shapes already in the span are dropped), makes the reduced model exact
  // at frequency 0 from every actuator to every sensor and represents x0 exactly.
  bool static_correction = false;
};

struct Material {
  std::string name;
  double E_Pa = 0.0;           // Young's modulus
  double G_Pa = 0.0;           // shear modulus (given, or E / (2 (1 + poisson)))
  double density_kg_m3 = 0.0;
};

struct Section {
  std::string name;
  double A_m2 = 0.0;   // area
  double Iy_m4 = 0.0;  // second moment of area about the element's local y axis (beams only)
  double Iz_m4 = 0.0;  // ... about the local z axis (beams only)
  double It_m4 = 0.0;  // torsion constant (beams only); polar inertia of the mass uses Iy + Iz
};

enum class ElementType { kBeam, kLink };

struct Element {
  int id = 0;                   // as in the file
  ElementType type = ElementType::kBeam;
  int node_a = 0, node_b = 0;   // 0-based indices into Building::nodes
  int material = 0;             // index into Building::materials
  int section = 0;              // index into Building::sections
  // Beams: a vector in the local x-y plane (need not be orthogonal to the axis). Default: global z, or
  // global x when the element is (nearly) parallel to z.
  Eigen::Vector3d orientation = Eigen::Vector3d::Zero();
  std::string group;            // free label, e.g. "column", "facade_diagonal"
};

// Fixed components of a node, in the order ux, uy, uz, rx, ry, rz.
struct Support {
  int node = 0;                 // 0-based index
  std::array<bool, 6> fixed{};
};

struct ActuatorSpec {
  std::string name;
  int element = 0;              // 0-based index into Building::elements: the actuator acts along it
  double force_max_N = 0.0;
  std::string can_interface;
  int can_node_id = 0;          // CANopen node id 1..127, unique per interface
  // Simulated cylinder dynamics (cylinder_sim; actuator_gw/cylinder_dynamics.hpp); unset = its defaults.
  std::optional<double> time_constant_s;     // first-order force lag, >= 0
  std::optional<double> rate_limit_N_per_s;  // force rate limit, > 0
};

struct SensorSpec {
  std::string name;
  SensorKind kind = SensorKind::kDisplacement;
  int actuator = -1;            // kStroke, kStrokeRate: 0-based actuator index
  int node = -1;                // kDisplacement, kVelocity: 0-based node index ...
  int component = -1;           // ... and component 0..5 (ux .. rz)
  int element = -1;             // kStrain: 0-based element index
  double noise_std = 0.0;       // in the sensor's SI unit (m, m/s, rad, rad/s, 1)
  int line = 0;                 // where it is in the file (0 = unknown), for messages
};

// A nodal load (force in N, moment in N m) in global axes.
struct NodalLoad {
  int node = 0;                 // 0-based index
  Eigen::Matrix<double, 6, 1> load = Eigen::Matrix<double, 6, 1>::Zero();
};

struct InitialCondition {
  enum class Kind { kRest, kStaticLoad, kState };
  Kind kind = Kind::kRest;
  std::vector<NodalLoad> loads;  // kStaticLoad: q0 = K^-1 f, p0 = 0
  Eigen::VectorXd q_m;           // kState: displacements (n_dof, DOF order above) ...
  Eigen::VectorXd qdot_m_s;      // ... and velocities (n_dof); p0 = M qdot
  int line = 0;                  // line of [initial_condition] (0 = unknown), for messages
};

// A parsed building file. Indices are 0-based; ids and names are kept for messages and labels.
struct Building {
  std::string name;
  std::string description;
  std::string source_path;
  std::vector<int> node_ids;                 // as in the file
  std::vector<Eigen::Vector3d> nodes;        // coordinates in m
  std::vector<Material> materials;
  std::vector<Section> sections;
  std::vector<Element> elements;
  std::vector<Support> supports;
  double rayleigh_alpha_per_s = 0.0;         // D = alpha M + beta K
  double rayleigh_beta_s = 0.0;
  std::vector<ActuatorSpec> actuators;
  std::vector<SensorSpec> sensors;
  InitialCondition initial;
  ReductionOptions reduction;                // the file's default reduction
};

// Reads and checks a building file. Throws BuildingError (file, key, line, what) on any problem: syntax,
// missing or mistyped keys, unknown names or ids, duplicate ids, zero-length elements, non-positive
// material or section values, actuators on missing elements, sensors on fixed DOFs.
Building parse_building_file(const std::string& path);
// The same from TOML text; `origin` names it in messages.
Building parse_building_string(const std::string& toml_text, const std::string& origin = "<string>");

// Assembles the model (see the top of this file). Throws BuildingError if the structure cannot carry the
// initial static load (K singular: a mechanism, or not enough supports) or a sensor sits on a fixed DOF.
PhModel assemble_model(const Building& building);

// = assemble_model(parse_building_file(path)).
PhModel load_model(const std::string& path);

// Index (0-based, into q) of a node's component (0..5 = ux..rz), or -1 if that DOF is fixed or absent.
// In the state x = (p, q) the displacement is x[n_dof + i] and the momentum x[i].
int dof_index(const PhModel& model, int node, int component);

// The DOF indices (0-based, into q, ascending) of all nodes at the highest level: the nodes whose
// z coordinate is within tolerance_m of the largest z. For the paper tower: nodes 25..28 (the roof), all
// six components each, 24 DOFs. The OCP's "top storey" weight uses them: the energy of the upmost level is
// 1/2 q_T^T K_TT q_T + 1/2 p_T^T (M^-1)_TT p_T over these indices (index i in p, n_dof + i in q).
std::vector<int> dofs_at_top_level(const PhModel& model, double tolerance_m = 1e-6);

// The same for any level z (nodes with |z_node - z_m| <= tolerance_m).
std::vector<int> dofs_at_level(const PhModel& model, double z_m, double tolerance_m = 1e-6);

// Nodal load vector over the free DOFs (n_dof) for a list of nodal loads; loads on fixed DOFs are dropped
// (the support takes them).
Eigen::VectorXd nodal_load_vector(const PhModel& model, const std::vector<NodalLoad>& loads);

// The static-deflection state x = (0, K^-1 f). Throws BuildingError if K is singular.
Eigen::VectorXd static_deflection_state(const PhModel& model, const Eigen::VectorXd& f_N);

// The mass and stiffness of a subset of the building's elements (those include(element) accepts), from the same
// element matrices as assemble_model() and mapped onto the model's free DOFs by dof_index() (components on
// fixed DOFs dropped); n_dof x n_dof, summed in element order, not symmetrised. model must carry the
// building's DOF labels (assemble_model(building)). mpc/paper_study.cpp weighs the top storey's elements so.
struct ElementSubsetMatrices {
  Eigen::MatrixXd M, K;
  int elements = 0;  // how many elements were included
};
ElementSubsetMatrices assemble_element_subset(const Building& building, const PhModel& model,
                                              const std::function<bool(const Element&)>& include);

// Total structural mass in kg (sum of rho A L over all elements, supports included).
double total_mass_kg(const Building& building);

// Component names "ux", "uy", "uz", "rx", "ry", "rz"; and the sensor kind's name in the file format
// ("stroke", "stroke_rate", "displacement", "velocity", "strain").
const char* component_name(int component);
const char* sensor_kind_name(SensorKind kind);

}  // namespace hil::model
