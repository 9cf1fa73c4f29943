#pragma once
// The linear port-Hamiltonian model of a structure (paper, eq. (pH) and (2.3)):
//
//   x' = (J - R) Q x + B u (+ B_ext f_ext),   y = B^T Q x,   H(x) = 1/2 x^T Q x,
//   x = (p, q) with p = M q' (momenta) and q the nodal DOFs,
//   J = [[0, -I], [I, 0]],  R = diag(D, 0),  Q = diag(M^-1, K),  B = [F_u; 0].
//
// PhModel is a plain value: the matrices are dense (n_state = 2 n_dof is a few hundred for the buildings
// this testbench targets; dense LAPACK-style kernels beat sparse ones at that size). It also carries the
// labels a controller or estimator needs (which DOF is which, actuators, sensors) so that every process
// builds exactly the same model from one building file (see model/building.hpp).

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace hil::model {

// One DOF: its node (0-based index into PhModel::nodes) and component 0..5 = ux, uy, uz, rx, ry, rz.
struct DofLabel {
  int node = 0;
  int component = 0;
};

struct ActuatorInfo {
  std::string name;
  int element = -1;          // hosting element (0-based), -1 if imported without geometry
  int node_a = -1, node_b = -1;
  double force_max_N = 0.0;  // box constraint |u| <= force_max_N
  std::string can_interface; // e.g. "vcan0"
  int can_node_id = 0;       // CANopen node id 1..127
};

enum class SensorKind { kStroke, kStrokeRate, kDisplacement, kVelocity, kStrain };

struct SensorInfo {
  std::string name;
  SensorKind kind = SensorKind::kDisplacement;
  double noise_std = 0.0;    // standard deviation of additive white noise, in the sensor's SI unit
  // Where it sits (0-based; -1 = not applicable): kStroke/kStrokeRate: actuator; kDisplacement/kVelocity:
  // node and component 0..5 (ux..rz); kStrain: element.
  int actuator = -1;
  int node = -1;
  int component = -1;
  int element = -1;
};

struct PhModel {
  std::string name;
  Eigen::MatrixXd M, D, K;   // n_dof x n_dof
  Eigen::MatrixXd Fu;        // n_dof x n_inputs: actuator forces -> nodal forces
  Eigen::MatrixXd J, R, Q, B;// n_state x n_state (B: n_state x n_inputs)
  Eigen::MatrixXd C;         // n_sensors x n_state: noise-free sensor outputs
  Eigen::VectorXd x0;        // initial state
  Eigen::VectorXd u_max;     // n_inputs, > 0
  std::vector<DofLabel> dofs;            // n_dof (may be empty for imported models)
  std::vector<Eigen::Vector3d> nodes;    // node coordinates in m
  std::vector<ActuatorInfo> actuators;   // n_inputs
  std::vector<SensorInfo> sensors;       // n_sensors
  double mass_kg = 0.0;                  // total structural mass (0 if unknown, e.g. imported models)

  int n_dof() const { return static_cast<int>(M.rows()); }
  int n_state() const { return static_cast<int>(Q.rows()); }
  int n_inputs() const { return static_cast<int>(B.cols()); }
  int n_sensors() const { return static_cast<int>(C.rows()); }
  // A = (J - R) Q.
  Eigen::MatrixXd A() const { return (J - R) * Q; }
};

// Builds J, R, Q, B from a second-order model M q'' + D q' + K q = F_u u. M must be symmetric positive
// definite, K symmetric positive semidefinite, D symmetric positive semidefinite; throws std::invalid_argument
// naming the matrix otherwise. C is left empty (0 x n_state), x0 zero, u_max = +inf.
PhModel make_ph_model(const Eigen::MatrixXd& M, const Eigen::MatrixXd& D, const Eigen::MatrixXd& K,
                      const Eigen::MatrixXd& Fu);

// Energy functions (paper, eq. (2.2)).
double hamiltonian(const PhModel& model, const Eigen::VectorXd& x);                // H(x) = 1/2 x^T Q x, J
Eigen::VectorXd output(const PhModel& model, const Eigen::VectorXd& x);           // y = B^T Q x, m/s
double supplied_power(const PhModel& model, const Eigen::VectorXd& x, const Eigen::VectorXd& u);  // u^T y, W
double dissipated_power(const PhModel& model, const Eigen::VectorXd& x);           // |R^1/2 Q x|^2, W

// The implicit midpoint rule with step h and the input held over the step:
//   x_{k+1} = x_k + h A (x_k + x_{k+1})/2 + h B u_k   <=>   x_{k+1} = Ad x_k + Bd u_k.
// It preserves the discrete energy balance exactly for this linear system:
//   H(x_{k+1}) - H(x_k) = h (u_k^T y_{k+1/2} - |R^1/2 Q x_{k+1/2}|^2),  x_{k+1/2} = (x_k + x_{k+1})/2.
struct MidpointDiscretisation {
  double h = 0.0;
  Eigen::MatrixXd Ad;  // (I - h/2 A)^-1 (I + h/2 A)
  Eigen::MatrixXd Bd;  // (I - h/2 A)^-1 h B
  Eigen::VectorXd step(const Eigen::VectorXd& x, const Eigen::VectorXd& u) const { return Ad * x + Bd * u; }
};
MidpointDiscretisation discretise_midpoint(const PhModel& model, double h);

// Energy of one midpoint step, for accounting: supplied h u^T y_{k+1/2}, dissipated h |R^1/2 Q x_{k+1/2}|^2.
struct StepEnergy {
  double supplied_J = 0.0;
  double dissipated_J = 0.0;
};
StepEnergy midpoint_step_energy(const PhModel& model, double h, const Eigen::VectorXd& x_k,
                                const Eigen::VectorXd& x_k1, const Eigen::VectorXd& u_k);

}  // namespace hil::model
