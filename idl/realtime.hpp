#pragma once
// Real-time scheduling for the loop's processes (plant_sim, estimator, mpc): SCHED_FIFO at a given priority
// and mlockall(MCL_CURRENT | MCL_FUTURE), so that neither a normal task nor a page fault delays a tick.
// Call it first thing in main(), before the DDS participant exists: threads inherit the policy, so the
// DDS receive and event threads that carry the loop's samples run at the same priority.
//   hil::rt::RealtimeResult r = hil::rt::enter_realtime(50);
//   if (!r.ok) spdlog::warn("{}", r.message);   // e.g. EPERM without CAP_SYS_NICE: runs as a normal task
// priority 0 does nothing (the default of every process's --rt-priority).
#include <string>

namespace hil::rt {

struct RealtimeResult {
  bool ok = true;        // both steps succeeded (or priority 0: nothing asked)
  std::string message;   // what was set, or what failed and why (errno text)
};

// priority: 1..99 for SCHED_FIFO (std::invalid_argument outside 0..99).
RealtimeResult enter_realtime(int priority);

// enter_realtime, then its message on the default spdlog logger (info when it worked, a warning when not,
// nothing for priority 0). The help text of every process's --rt-priority is kHelp.
RealtimeResult enter_realtime_logged(int priority);
inline constexpr const char* kHelp =
    "SCHED_FIFO priority 1-99 and locked memory for this process, set before DDS starts (0: normal scheduling)";

}  // namespace hil::rt
