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

// Sets every thread of this process except the calling one to `priority` (1..99: SCHED_FIFO; 0: normal
// scheduling), for a loop whose middleware must run below it: the loop's thread keeps its own, Fast DDS's
// receive and event threads (and any other thread made before the call) take `priority`, and the threads they
// make later inherit it. The threads come from /proc/self/task. Returns how many threads were changed, or -1
// with `error` set when one could not be (e.g. EPERM); std::invalid_argument outside 0..99.
int set_other_threads_priority(int priority, std::string* error = nullptr);
inline constexpr const char* kDdsHelp =
    "scheduling of the process's other threads (Fast DDS's) once its loop starts: SCHED_FIFO 1-99, or 0 for "
    "normal scheduling; -1: the same as --rt-priority (they inherit it)";

}  // namespace hil::rt
