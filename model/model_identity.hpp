#pragma once
// The identity of a model, so that processes can refuse to run against a different one: plant_sim publishes
// it on model/info (plant_sim/model_identity.hpp, ModelInfo), the estimator and the MPC compare it with the
// model they built themselves.
//
//   building_hash = FNV-1a 64 of the building file's bytes, 16 lowercase hex digits;
//   matrix_hash   = FNV-1a 64 over, for J, R, Q, B in this order, rows and cols as int64 little-endian, then the
//                   entries as IEEE doubles in column-major order (Eigen's storage), 16 hex digits.
// Any process that builds the model from the same file on the same kind of machine gets the same digests.
#include <cstddef>
#include <cstdint>
#include <string>

#include "model/ph_model.hpp"

namespace hil::model {

uint64_t fnv1a64(const void* data, size_t size, uint64_t state = 0xcbf29ce484222325ULL);
std::string hex64(uint64_t value);
// Throws std::runtime_error if the file cannot be read.
std::string file_hash(const std::string& path);
std::string matrix_hash(const PhModel& model);

}  // namespace hil::model
