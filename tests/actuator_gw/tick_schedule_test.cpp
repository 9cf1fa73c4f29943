// TickSchedule (actuator_gw/tick_schedule.hpp): absolute deadlines; late ticks keep the grid; only a whole
// lost period is skipped, and counted.
#include "actuator_gw/tick_schedule.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

namespace hil::can {
namespace {

constexpr int64_t kP = 10'000'000;  // 10 ms

TEST(TickSchedule, OnTimeTicksFollowTheGrid) {
  TickSchedule s(1000 + kP, kP);
  EXPECT_FALSE(s.due(1000 + kP - 1));
  EXPECT_EQ(s.advance(1000 + kP - 1), 0u);  // early: no tick
  EXPECT_EQ(s.ticks(), 0u);
  EXPECT_EQ(s.deadline(), 1000 + kP);
  for (int k = 1; k <= 100; ++k) {
    ASSERT_TRUE(s.due(1000 + k * kP));
    EXPECT_EQ(s.advance(1000 + k * kP + 50'000), 0u);  // 50 us late each time
  }
  EXPECT_EQ(s.ticks(), 100u);
  EXPECT_EQ(s.missed(), 0u);
  EXPECT_EQ(s.deadline(), 1000 + 101 * kP);  // no drift: the lateness does not accumulate
  EXPECT_EQ(s.last_late_ns(), 50'000);
}

TEST(TickSchedule, ALateTickKeepsTheGrid) {
  // The old loop's "if (next_tick < now) next_tick = now + period" restarted the grid after every overrun
  // and so lost rate; here a tick 9.9 ms late is sent late and the next deadline is still the grid's.
  TickSchedule s(kP, kP);
  EXPECT_EQ(s.advance(kP + 9'900'000), 0u);
  EXPECT_EQ(s.deadline(), 2 * kP);
  EXPECT_TRUE(s.due(2 * kP));
  EXPECT_EQ(s.advance(2 * kP), 0u);
  EXPECT_EQ(s.deadline(), 3 * kP);
  EXPECT_EQ(s.missed(), 0u);
  EXPECT_EQ(s.max_late_ns(), 9'900'000);
}

TEST(TickSchedule, WholeLostPeriodsAreSkippedAndCounted) {
  TickSchedule s(kP, kP);
  // 2.5 periods late: the grid points 2P and 3P passed; this tick stands for 3P, the next is 4P.
  EXPECT_EQ(s.advance(kP + 25'000'000), 2u);
  EXPECT_EQ(s.missed(), 2u);
  EXPECT_EQ(s.deadline(), 4 * kP);
  EXPECT_FALSE(s.due(kP + 25'000'000));  // no burst of catch-up ticks
  // Exactly one period late: the next grid point is now, it is skipped too.
  EXPECT_EQ(s.advance(5 * kP), 1u);
  EXPECT_EQ(s.deadline(), 6 * kP);
  EXPECT_EQ(s.missed(), 3u);
  EXPECT_EQ(s.ticks(), 2u);
}

TEST(TickSchedule, WaitIsClampedToTheDeadlineAndTheLimit) {
  TickSchedule s(kP, kP);
  EXPECT_EQ(s.wait_ns(0, 1'000'000), 1'000'000);
  EXPECT_EQ(s.wait_ns(kP - 300, 1'000'000), 300);
  EXPECT_EQ(s.wait_ns(kP + 5, 1'000'000), 0);
  EXPECT_THROW(TickSchedule(0, 0), std::invalid_argument);
}

}  // namespace
}  // namespace hil::can
