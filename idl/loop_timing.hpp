#pragma once
// Where a periodic loop's lateness comes from (actuator_gw's and cylinder_sim's loops, and bench_timer's empty
// one: docs/rig-guest.md, "Priorities inside the guest" and "Stalls in the guest"), from clock reads the loops
// make anyway: wake_late, how much later than it
// asked a loop got the CPU back after a wait (its timeout, or a frame or command that came before it); work,
// wake-up to the end of an iteration that did something. Of each the largest (us) and how many were above
// 5 ms; in the summary JSON as wake_late_max_us, wake_late_over_5ms, work_max_us, work_over_5ms. The first
// kMaxEvents above 5 ms of each are kept with the wall clock (CLOCK_REALTIME) at which they ended, as
// wake_late_events / work_events: [[t_s, ms], ...], so that one loop's stall can be set beside another's and
// beside rig_floor's (bench_timer's late_events, the same Figure) in the same guest. Pure.
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "idl/json.hpp"

namespace hil {

struct LoopTiming {
  static constexpr std::size_t kMaxEvents = 32;
  static constexpr int64_t kEventNs = 5'000'000;
  struct Figure {
    double max_us = 0.0;
    uint64_t over_5ms = 0;
    std::vector<std::pair<int64_t, int64_t>> events;  // (CLOCK_REALTIME ns at the end, duration ns), first few
    // ns: the lateness or the work; at_realtime_ns: when it ended (0: unknown, then no event is kept).
    void note_ns(int64_t ns, int64_t at_realtime_ns = 0) {
      if (ns <= 0) return;
      max_us = std::max(max_us, 1e-3 * static_cast<double>(ns));
      if (ns <= kEventNs) return;
      ++over_5ms;
      if (at_realtime_ns != 0 && events.size() < kMaxEvents) events.emplace_back(at_realtime_ns, ns);
    }
  };
  Figure wake_late, work;

  // [[t_s (ms resolution), ms (0.1 ms)], ...]
  static hil::Json events_json(const Figure& f) {
    hil::Json a = hil::Json::array();
    for (const auto& [t, ns] : f.events)
      a.push_back({hil::json::rounded(1e-9 * static_cast<double>(t), 3), hil::json::rounded(1e-6 * static_cast<double>(ns), 1)});
    return a;
  }

  // The four keys, in this order, the largest rounded to 0.1 us; then the two event lists.
  void add_to(hil::Json& j) const {
    j["wake_late_max_us"] = hil::json::rounded(wake_late.max_us, 1);
    j["wake_late_over_5ms"] = wake_late.over_5ms;
    j["work_max_us"] = hil::json::rounded(work.max_us, 1);
    j["work_over_5ms"] = work.over_5ms;
    j["wake_late_events"] = events_json(wake_late);
    j["work_events"] = events_json(work);
  }
};

}  // namespace hil
