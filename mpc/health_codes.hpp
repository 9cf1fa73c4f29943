#pragma once
// HealthEvent codes the mpc publishes on system/health (source "mpc"), and its exit codes. docs/mpc.md lists
// them with their meaning; mpc/mpc_loop.hpp says when each one is reported.
#include <cstdint>

namespace hil::mpc {

inline constexpr uint32_t kHealthMpcStarted = 7000;           // INFO: configuration line
inline constexpr uint32_t kHealthMpcBadState = 7001;          // ERROR: a state sample rejected
inline constexpr uint32_t kHealthMpcOverrun = 7002;           // WARNING: solve over budget (first 5, every 100th)
inline constexpr uint32_t kHealthMpcActuatorExcluded = 7003;  // WARNING: an actuator out of the problem
inline constexpr uint32_t kHealthMpcActuatorRestored = 7004;  // INFO: back in the problem
inline constexpr uint32_t kHealthMpcShiftedPlan = 7005;       // WARNING: solver result not finite, shifted plan
inline constexpr uint32_t kHealthMpcFinished = 7006;          // INFO: the summary JSON
inline constexpr uint32_t kHealthMpcBadActuatorState = 7007;  // ERROR: an actuators/state sample rejected (once)
inline constexpr uint32_t kHealthMpcModelMismatch = 7008;     // FATAL: model/info differs from the own model
inline constexpr uint32_t kHealthMpcUnknownActuator = 7009;   // WARNING: a health event names an unknown actuator
inline constexpr uint32_t kHealthMpcStatesSkipped = 7010;     // WARNING: queued states skipped after a stall
inline constexpr uint32_t kHealthMpcReadersMissing = 7011;    // WARNING: fewer mpc/command readers than expected at start

inline constexpr int kExitModelMismatch = 3;  // after kHealthMpcModelMismatch

}  // namespace hil::mpc
