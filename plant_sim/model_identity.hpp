#pragma once
// The identity of the model plant_sim simulates, published on model/info (ModelInfo, transient local) so
// that the estimator and the MPC can refuse to run against a different model.
//
// The digests are defined in model/model_identity.hpp (shared with the estimator and the MPC).
#include <cstdint>
#include <string>

#include "idl/hil_types.h"
#include "model/model_identity.hpp"
#include "model/ph_model.hpp"

namespace hil::plant {

// ModelInfo for model (building_file may be empty for a synthetic model: building_hash is then "none").
hil::msg::ModelInfo make_model_info(const model::PhModel& model, const std::string& building_file,
                                    double control_period_s, double sensor_period_s);

}  // namespace hil::plant
