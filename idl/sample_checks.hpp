#pragma once
// Validation of DDS samples at the receiving end: what a process checks before it lets a sample near its
// numerics or the bus. Every process that reads a topic from another process calls the check for that type;
// a rejected sample is never used, and the process says so (a HealthEvent or a log line with the reason).
//
//   if (auto why = hil::dds::check_state_estimate(sample, n_state)) { report(*why); keep_previous(); }
//
// Each check returns std::nullopt for an acceptable sample, else one line naming the field, the index, the
// value and the bound. The checks are pure functions (no DDS entities): the fuzz target
// tests/fuzz/dds_sample_fuzz.cpp feeds them samples decoded from arbitrary bytes by the generated
// PubSubTypes, exactly as a DataReader would.

#include <cstddef>
#include <optional>
#include <span>
#include <string>

#include "idl/actuator_status.hpp"
#include "idl/command_expiry.hpp"  // command_expired, command_input_at, kMaxPlanRows
#include "idl/hil_types.h"

namespace hil::dds {

// A force vector (mpc/command, actuators/state): n entries, all finite, |f_i| <= force_max_N[i] (1 + tol).
std::optional<std::string> check_force_vector(std::span<const double> force_N, std::span<const double> force_max_N,
                                              double limit_tolerance = 0.0);

// mpc/command: the force vector above, and valid_until_ns >= stamp_ns; its plan (if any) at most
// kMaxPlanRows rows of the force vector's length, each a force vector as above, and plan_step_ns > 0; a
// plan_step_ns without a plan is refused too.
std::optional<std::string> check_actuator_command(const msg::ActuatorCommand& c, std::span<const double> force_max_N,
                                                  double limit_tolerance = 0.0);

// actuators/state: force_N, stroke_m and status all of length n_actuators, forces and strokes finite, every
// status byte well formed: bits 0..2 a device state 0..kMaxDeviceState (NOT_READY .. FAULT_DISABLED), bit 3
// not carried (then exactly 0x08 with force 0 and stroke 0: another gateway's cylinder), bits 4..5 zero, bit 6
// node lost, bit 7 no TPDO (idl/actuator_status.hpp); at least one cylinder carried.
std::optional<std::string> check_actuator_state(const msg::ActuatorState& s, std::size_t n_actuators);

// A state vector (plant/truth's x, estimator/state's x): length n_state, all finite.
std::optional<std::string> check_state_vector(std::span<const double> x, std::size_t n_state);

// estimator/state: x of length n_state and finite; std_dev empty or of length n_state, finite and >= 0.
std::optional<std::string> check_state_estimate(const msg::StateEstimate& s, std::size_t n_state);

// plant/sensors: values of length n_sensors; valid empty (all valid) or of length n_sensors; every value that
// is flagged valid is finite.
std::optional<std::string> check_sensor_frame(const msg::SensorFrame& f, std::size_t n_sensors);

// model/info: n_state == 2 n_dof; one name and one positive finite force limit per actuator; one name per
// sensor; positive finite periods.
std::optional<std::string> check_model_info(const msg::ModelInfo& m);

// model/info against the model this process built itself: the same matrix hash (model/model_identity.hpp)
// and sizes. n_sensors < 0 skips the sensor count (the MPC does not use sensors). The text says what
// differs and what to do.
std::optional<std::string> check_model_info_matches(const msg::ModelInfo& info, const std::string& own_matrix_hash,
                                                    std::size_t own_n_state, std::size_t own_n_actuators,
                                                    long own_n_sensors = -1);

// system/fault: a target and a kind (not empty, no control characters), finite parameters, a finite
// duration >= 0.
std::optional<std::string> check_fault_command(const msg::FaultCommand& f);

}  // namespace hil::dds
