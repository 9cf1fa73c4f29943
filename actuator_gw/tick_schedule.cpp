#include "actuator_gw/tick_schedule.hpp"

#include <stdexcept>

namespace hil::can {

TickSchedule::TickSchedule(int64_t first_deadline_ns, int64_t period_ns)
    : deadline_(first_deadline_ns), period_(period_ns) {
  if (period_ns <= 0) throw std::invalid_argument("TickSchedule: period must be > 0 ns");
}

int64_t TickSchedule::wait_ns(int64_t now_ns, int64_t max_wait_ns) const {
  const int64_t left = deadline_ - now_ns;
  if (left <= 0) return 0;
  return left < max_wait_ns ? left : max_wait_ns;
}

uint64_t TickSchedule::advance(int64_t now_ns) {
  if (now_ns < deadline_) return 0;
  const int64_t late = now_ns - deadline_;
  last_late_ = late;
  if (late > max_late_) max_late_ = late;
  ++ticks_;
  // Grid points in (deadline, now]: their periods are lost; this tick stands for the newest of them.
  const uint64_t skipped = static_cast<uint64_t>(late / period_);
  missed_ += skipped;
  deadline_ += static_cast<int64_t>(skipped + 1) * period_;
  return skipped;
}

}  // namespace hil::can
