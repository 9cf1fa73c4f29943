#pragma once
// The identity of the model plant_sim simulates, published on model/info (ModelInfo, transient local) so
// that the estimator and the MPC can refuse to run against a different model.
//
//   building_hash = FNV-1a 64 of the building file's bytes, 16 lowercase hex digits;
//   matrix_hash   = FNV-1a 64 over, for J, R, Q, B in this order, rows and cols as int64 little-endian, then the
//                   entries as IEEE doubles in column-major order (Eigen's storage), 16 hex digits.
// Any process that builds the model from the same file on the same kind of machine gets the same digests.
// (This belongs in model/ so every process uses one definition; until it moves, link hil_plant_sim or copy
// the 20 lines below.)
#include <cstdint>
#include <string>

#include "idl/hil_types.h"
#include "model/ph_model.hpp"

namespace hil::plant {

uint64_t fnv1a64(const void* data, size_t size, uint64_t state = 0xcbf29ce484222325ULL);
std::string hex64(uint64_t value);
// Throws std::runtime_error if the file cannot be read.
std::string file_hash(const std::string& path);
std::string matrix_hash(const model::PhModel& model);

// ModelInfo for model (building_file may be empty for a synthetic model: building_hash is then "none").
hil::msg::ModelInfo make_model_info(const model::PhModel& model, const std::string& building_file,
                                    double control_period_s, double sensor_period_s);

}  // namespace hil::plant
