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

namespace hil::plant {

// HealthEvent codes published by plant_sim on system/health (source "plant_sim").
enum HealthCode : uint32_t {
  kHealthStarted = 5000,           // info: model, mode, rates
  kHealthForceRejected = 5001,     // error: a force vector failed the check above; previous forces kept
  kHealthLockstepTimeout = 5002,   // warning: no force input for a lockstep tick within the timeout
  kHealthFaultRejected = 5003,     // warning: an invalid FaultCommand addressed to plant_sim
  kHealthFaultApplied = 5004,      // info: a FaultCommand was applied
  kHealthLate = 5005,              // warning: real time: a tick published later than the lateness limit
  kHealthStartupTimeout = 5006,    // the peers never matched before tick 0: fatal in lockstep, a warning in real time
  kHealthFinished = 5007,          // info: the run ended; text carries the summary
  kHealthIntegratorFailed = 5008,  // fatal: SUNDIALS failed
  kHealthCommandExpired = 5009,    // error: the command in effect passed its valid_until with no newer valid
                                   //        one; forces are zero (the passive safe state) until a fresh one
  kHealthCommandResumed = 5010,    // info: a fresh command after an expiry; its forces are applied again
};

// One force input, whichever topic it came from.
struct ForceInput {
  uint64_t stamp_ns = 0;       // the tick it answers (lockstep: must equal the tick's stamp)
  uint64_t seq = 0;            // the sender's sequence number (logged only)
  uint64_t valid_until_ns = 0; // ActuatorCommand::valid_until_ns; 0 = no expiry (ActuatorState)
  std::vector<double> force_N;
};

// Returns an error text (what, which entry, what limit) if the vector must be rejected, else std::nullopt.
std::optional<std::string> check_forces(const std::vector<double>& force_N, const Eigen::VectorXd& u_max_N,
                                        double limit_tolerance = 0.0);

}  // namespace hil::plant
