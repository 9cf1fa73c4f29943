#pragma once
// Ipopt (Debian's coinor-libipopt-dev, MUMPS) as an independent reference for the OCP of mpc/ocp.hpp.
// For tests and benchmarks only, never in a control loop.
//
// It solves the same discrete problem in its sparse form with states, in physical coordinates
// (velocities v = qdot and displacements q, so no M^-1 appears and M, D, K stay sparse), without any
// modal transformation: variables (v_k, q_k) for k = 1..N and the scaled inputs w_k = u_k / u_max, k < N;
// constraints, the implicit midpoint rule row-normalised,
//   (M + h/2 D) v_{k+1} + h/2 K q_{k+1} + (h/2 D - M) v_k + h/2 K q_k - h F_u u_k = 0,
//   q_{k+1} - q_k - h/2 (v_k + v_{k+1}) = 0;
// objective, in its least-squares form with v_{k+1/2} = (v_k + v_{k+1}) / 2 and W_v, W_q the blocks of W
// in (v, q) (W = Q: W_v = M, W_q = K),
//   supplied energy: 1/2 v_N^T M v_N + 1/2 q_N^T K q_N - H(x_0) + h sum (v^T (W_v + D) v + q^T W_q q)_{k+1/2}
//   quadratic:       h sum (v^T W_v v + q^T W_q q)_{k+1/2} + mu h sum |u_k|^2.
// The Hessian and Jacobian are constant and given exactly.

#include <string>

#include <Eigen/Dense>

#include "model/ph_model.hpp"
#include "mpc/ocp.hpp"

namespace hil::mpc {

struct IpoptOptions {
  double tol = 1e-10;            // Ipopt's "tol" (scaled NLP error)
  int max_iterations = 500;
  double max_cpu_s = 1e6;        // Ipopt's max_cpu_time
  int print_level = 0;           // Ipopt's print_level (0 = silent, 5 = its default)
  std::string linear_solver = "mumps";
};

struct IpoptSolution {
  Eigen::MatrixXd v;       // scaled inputs u / u_max, m x N
  Eigen::MatrixXd u_N;     // inputs in N
  double objective = 0.0;  // J, same definition as ModalOcp::objective
  int iterations = 0;
  double solve_s = 0.0;    // wall time including problem set-up
  bool success = false;
  std::string status;      // Ipopt's return status
};

// Solves the OCP of `spec` for `model` from x0 with Ipopt. Throws std::runtime_error if Ipopt cannot be
// initialised.
IpoptSolution solve_with_ipopt(const hil::model::PhModel& model, const OcpSpec& spec, const Eigen::VectorXd& x0,
                               const IpoptOptions& options = {});

}  // namespace hil::mpc
