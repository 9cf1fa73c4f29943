#pragma once
// The expiry of an mpc/command and which of its inputs is in force: one rule for every consumer (plant_sim's
// ideal actuators, the estimator's force history, actuator_gw). Header-only and free of the topic types, so
// that the DDS-free gateway core (actuator_gw/gateway.hpp) uses the same rule as the processes.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <optional>

namespace hil::dds {

// The most planned rows an mpc/command may carry (idl/hil_types.idl, ActuatorCommand::plan_force_N).
inline constexpr std::size_t kMaxPlanRows = 100;

// The expiry rule of mpc/command, one for every consumer: a command with valid_until_ns (0 = none, as for
// actuators/state) may be applied at time t_ns up to and including valid_until. plant_sim rejects a command
// that arrives expired and replaces an expired one by zero forces; the estimator models the same.
inline bool command_expired(uint64_t valid_until_ns, uint64_t t_ns) { return valid_until_ns != 0 && valid_until_ns < t_ns; }

// Which of a command's inputs applies at time t_ns (the plan-aware consumers' rule, actuator_gw's): 0 for
// force_N (t up to and including stamp + step), j >= 1 for plan row j-1 (planned for the interval
// (stamp + j step, stamp + (j+1) step]), std::nullopt once the command has expired. The intervals close at
// their end as valid_until does: a consumer that reads t as "the stamp plus the time since the command came"
// sends force_N at the first period after its arrival and row j-1 at the (j+1)-th. Without a plan (plan_rows 0
// or plan_step_ns 0) this is command_expired's rule; with one the command lasts plan_rows steps beyond
// valid_until_ns, and the last row stays in force until then.
inline std::optional<std::size_t> command_input_at(uint64_t stamp_ns, uint64_t valid_until_ns, uint64_t plan_step_ns,
                                                   std::size_t plan_rows, uint64_t t_ns) {
  if (plan_rows == 0 || plan_step_ns == 0) {
    if (command_expired(valid_until_ns, t_ns)) return std::nullopt;
    return std::size_t{0};
  }
  uint64_t extra = 0, end = 0;  // saturating: a sample's fields are anything the fuzzer sends
  if (__builtin_mul_overflow(static_cast<uint64_t>(plan_rows), plan_step_ns, &extra) ||
      __builtin_add_overflow(valid_until_ns, extra, &end))
    end = UINT64_MAX;
  if (valid_until_ns != 0 && t_ns > end) return std::nullopt;
  if (t_ns <= stamp_ns) return std::size_t{0};
  const uint64_t steps = (t_ns - stamp_ns - 1) / plan_step_ns;
  return static_cast<std::size_t>(std::min<uint64_t>(steps, plan_rows));
}

}  // namespace hil::dds
