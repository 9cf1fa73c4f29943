#pragma once
// The boundary between the topics that carry forces into the plant (mpc/command in ideal-actuator mode,
// actuators/state when cylinders are on CAN) and the integrator: a force vector is checked here and only a
// vector that passes ever reaches PlantIntegrator::set_forces().
//
// A force vector is rejected when it has the wrong length (not n_actuators), a NaN or infinity, or an entry
// with |f_i| > u_max_i (1 + limit_tolerance). What the plant does then (plant_sim/plant_loop.hpp): it
// publishes a HealthEvent (code kHealthForceRejected) naming the tick, the entry and the reason, and keeps
// the forces it applied before (zero before the first accepted input): it never applies any part of a
// rejected vector and never clips one into range.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "idl/registry.hpp"

namespace hil::plant {

// HealthEvent codes published by plant_sim on system/health (source "plant_sim"): the registry's
// (idl/registry.hpp, docs/registry.md).
using namespace hil::codes::plant_sim;

// One force input, whichever topic it came from.
struct ForceInput {
  uint64_t stamp_ns = 0;       // the tick it answers (lockstep: must equal the tick's stamp)
  uint64_t seq = 0;            // the sender's sequence number (logged only)
  uint64_t valid_until_ns = 0; // ActuatorCommand::valid_until_ns; 0 = no expiry (ActuatorState)
  std::vector<double> force_N;
  // The input carries a command: always for mpc/command; for actuators/state, at least one cylinder it carries
  // is ACTIVE (a gateway's states before its first valid command have every cylinder in HOLD). The real-time
  // start handshake (PlantConfig::realtime_start) waits for such an input.
  bool carries_command = true;
};

// Returns an error text (what, which entry, what limit) if the vector must be rejected, else std::nullopt.
std::optional<std::string> check_forces(const std::vector<double>& force_N, const Eigen::VectorXd& u_max_N,
                                        double limit_tolerance = 0.0);

}  // namespace hil::plant
