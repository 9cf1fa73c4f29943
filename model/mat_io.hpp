#pragma once
// Import and export of models as MAT files (matio), so that users of the Matlab framework ph_fem can bring
// their own structures and compare results in Matlab.
//
// load_mat_model reads, by variable name (dense or sparse double matrices, MAT v5 or v7.3):
//   second-order form:  M, K, D (n x n) and F_u (or Fu) (n x m)       -> make_ph_model(M, D, K, F_u)
//   or pH form:         J, R, Q (N x N) and B (N x m)
// and, optionally in both cases, C (s x N, sensor outputs over the state), x0 (N), u_max (m, > 0; default
// +inf) and sensor_noise_std (s). When M and K are present they win. A pH-form file whose J, R, Q have the
// canonical structure J = [[0,-I],[I,0]], R = blkdiag(D, 0), Q = blkdiag(M^-1, K) is turned back into second-
// order form (M = Q11^-1, K = Q22, D = R11, F_u = top of B) so that modal reduction works on it; otherwise
// the model keeps its general J, R, Q, B and has no M, D, K (n_dof() == 0, no modal reduction).
// Imported models carry no geometry: dofs and nodes are empty, actuators are named u1..um with element -1,
// sensors s1..ss with kind kDisplacement (the kind is unknown). Errors throw BuildingError naming the file,
// the variable and what is wrong.
//
// save_mat_model writes M, K, D, F_u, J, R, Q, B, C, x0, u_max and sensor_noise_std (dense doubles, MAT v5,
// zlib-compressed); load_mat_model reads such a file back into an identical model (up to the labels).

#include <string>

#include "model/ph_model.hpp"

namespace hil::model {

PhModel load_mat_model(const std::string& path);
void save_mat_model(const PhModel& model, const std::string& path);

}  // namespace hil::model
