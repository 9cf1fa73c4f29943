#pragma once
// Control-period deadlines on an absolute grid (docs/actuator_gw.md, "Timing").
//
// Deadline k is first + k * period (CLOCK_MONOTONIC nanoseconds, given by the caller; the helper reads no
// clock). The caller makes the tick when now >= deadline() and then calls advance(now):
//   - a late tick is late, but the grid stays: the next deadline is the next grid point, even if it is
//     soon (so the rate stays exactly 1 / period however late single ticks are);
//   - only when a whole period or more was lost (now >= deadline() + period) are the grid points in
//     (deadline(), now] skipped, never made up in a burst, and counted as missed.
// Pure; a test drives it with made-up times.
#include <cstdint>

namespace hil::can {

class TickSchedule final {
 public:
  // Throws std::invalid_argument unless period_ns > 0.
  TickSchedule(int64_t first_deadline_ns, int64_t period_ns);

  int64_t deadline() const { return deadline_; }
  int64_t period_ns() const { return period_; }
  bool due(int64_t now_ns) const { return now_ns >= deadline_; }
  // Time to wait from now until the deadline, within [0, max_wait_ns].
  int64_t wait_ns(int64_t now_ns, int64_t max_wait_ns) const;

  // The tick of deadline() was made at now_ns (>= deadline(); an early call does not advance and returns 0).
  // Returns the number of grid points skipped by this call (0 unless a whole period or more was lost).
  uint64_t advance(int64_t now_ns);

  // Moves the grid by delta_ns (> 0: later): the next deadline and all after it (SyncPhaseLock's correction).
  void shift(int64_t delta_ns) { deadline_ += delta_ns; }

  uint64_t ticks() const { return ticks_; }    // ticks made (advance calls that advanced)
  uint64_t missed() const { return missed_; }  // grid points skipped in total
  int64_t last_late_ns() const { return last_late_; }  // now - deadline of the last tick
  int64_t max_late_ns() const { return max_late_; }

 private:
  int64_t deadline_;
  int64_t period_;
  uint64_t ticks_ = 0;
  uint64_t missed_ = 0;
  int64_t last_late_ = 0;
  int64_t max_late_ = 0;
};

}  // namespace hil::can
