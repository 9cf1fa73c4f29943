#pragma once
// Where a periodic loop's lateness comes from (actuator_gw's and cylinder_sim's loops; docs/rig-guest.md,
// "Priorities inside the guest"), from clock reads the loops make anyway: wake_late, how much later than it
// asked a loop got the CPU back after a wait (its timeout, or a frame or command that came before it); work,
// wake-up to the end of an iteration that did something. Of each the largest (us) and how many were above
// 5 ms; in the summary JSON as wake_late_max_us, wake_late_over_5ms, work_max_us, work_over_5ms. Pure.
#include <algorithm>
#include <cstdint>

#include "idl/json.hpp"

namespace hil::can {

struct LoopTiming {
  struct Figure {
    double max_us = 0.0;
    uint64_t over_5ms = 0;
    void note_ns(int64_t ns) {
      if (ns <= 0) return;
      max_us = std::max(max_us, 1e-3 * static_cast<double>(ns));
      if (ns > 5'000'000) ++over_5ms;
    }
  };
  Figure wake_late, work;

  // The four keys, in this order, the largest rounded to 0.1 us.
  void add_to(hil::Json& j) const {
    j["wake_late_max_us"] = hil::json::rounded(wake_late.max_us, 1);
    j["wake_late_over_5ms"] = wake_late.over_5ms;
    j["work_max_us"] = hil::json::rounded(work.max_us, 1);
    j["work_over_5ms"] = work.over_5ms;
  }
};

}  // namespace hil::can
