// SyncPhaseLock (actuator_gw/sync_phase_lock.hpp) driving a TickSchedule with made-up times: commands that
// arrive at an arbitrary phase of the gateway's free SYNC grid end up arriving about `margin` before their
// SYNC, with every period within T +- max_slew on the way; the shorter way round is taken; a controller whose
// clock runs at another rate is followed; jitter inside the deadband moves nothing; bad options throw.
#include "actuator_gw/sync_phase_lock.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "actuator_gw/tick_schedule.hpp"

namespace hil::can {
namespace {

constexpr int64_t kT = 10'000'000;  // 10 ms
constexpr int64_t kMs = 1'000'000;

struct LockRun {
  std::vector<int64_t> leads;    // arrival -> the SYNC that carries it, per command
  std::vector<int64_t> periods;  // SYNC to SYNC
  SyncPhaseLock lock;
};

// Commands arrive at first_arrival + k * (kT + drift) + jitter(k) (jitter in [0, jitter_max)); the gateway
// ticks at its grid (on time) and corrects after each SYNC.
LockRun simulate(int64_t first_arrival, int periods, int64_t jitter_max, int64_t drift = 0, SyncPhaseLockOptions o = {}) {
  LockRun r{{}, {}, SyncPhaseLock(kT, o)};
  TickSchedule ticks(kT, kT);
  int64_t last_sync = 0;
  int k = 0;
  uint64_t rng = 12345;
  auto jitter = [&] {
    rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
    return jitter_max > 0 ? static_cast<int64_t>((rng >> 33) % static_cast<uint64_t>(jitter_max)) : 0;
  };
  int64_t next_arrival = first_arrival + jitter();
  std::vector<int64_t> pending;  // arrivals waiting for their SYNC
  for (int n = 0; n < periods; ++n) {
    const int64_t sync = ticks.deadline();
    while (next_arrival < sync) {  // commands before this SYNC
      r.lock.on_command(next_arrival, sync);
      pending.push_back(next_arrival);
      ++k;
      next_arrival = first_arrival + k * (kT + drift) + jitter();
    }
    for (int64_t a : pending) r.leads.push_back(sync - a);
    pending.clear();
    if (n > 0) r.periods.push_back(sync - last_sync);
    last_sync = sync;
    ticks.advance(sync);
    ticks.shift(r.lock.correction());
  }
  return r;
}

void expect_locked(const LockRun& r, const SyncPhaseLockOptions& o, int64_t jitter_max, const char* what) {
  ASSERT_GT(r.leads.size(), 200u) << what;
  const std::vector<int64_t> tail(r.leads.end() - 150, r.leads.end());
  int late = 0;
  for (int64_t lead : tail) {
    late += lead < o.margin_ns - o.deadband_ns ? 1 : 0;
    EXPECT_LT(lead, o.margin_ns + jitter_max + o.deadband_ns + o.max_slew_ns) << what << ": no long wait for the SYNC";
    EXPECT_GT(lead, 0) << what;
  }
  // Within the deadband of the margin for most: the miss fraction (10 %) and the quantile's noise over 16.
  EXPECT_LE(late, 0.2 * static_cast<double>(tail.size())) << what << ": most commands arrive about margin early";
  for (int64_t p : r.periods) {
    EXPECT_GE(p, kT - o.max_slew_ns) << what;
    EXPECT_LE(p, kT + o.max_slew_ns) << what;
  }
}

TEST(SyncPhaseLock, LocksFromAnyPhaseAndKeepsEveryPeriodWithinTheSlew) {
  const SyncPhaseLockOptions o;
  for (int64_t phase : {int64_t{0}, 1 * kMs, 3 * kMs, 5 * kMs, 7 * kMs, 9 * kMs + 900'000}) {
    const LockRun r = simulate(kT + phase, 400, 600'000);
    expect_locked(r, o, 600'000, "phase");
    EXPECT_NEAR(static_cast<double>(r.lock.median_lead_ns()), static_cast<double>(o.margin_ns + 300'000), 0.8 * kMs);
  }
}

TEST(SyncPhaseLock, TakesTheShorterWayRound) {
  // Arrivals 1 ms after each SYNC (lead 9 ms): 2 ms later, not 8 ms earlier.
  const LockRun r = simulate(kT + 1 * kMs, 100, 0);
  EXPECT_EQ(r.lock.moved_ns(), 2 * kMs);
  EXPECT_EQ(r.leads.back(), SyncPhaseLockOptions{}.margin_ns);
  // Arrivals 5.5 ms before each SYNC (lead 5.5 ms): 4.5 ms earlier.
  const LockRun e = simulate(kT - 5'500'000 + kT, 100, 0);
  EXPECT_EQ(e.lock.moved_ns(), -4'500'000);
}

TEST(SyncPhaseLock, FollowsAControllerClockOfAnotherRate) {
  const SyncPhaseLockOptions o;
  for (int64_t drift : {int64_t{-20'000}, int64_t{20'000}}) {  // 0.2 % fast or slow
    const LockRun r = simulate(kT + 4 * kMs, 1000, 300'000, drift);
    expect_locked(r, o, 300'000 + 200'000, "drift");
  }
}

TEST(SyncPhaseLock, JitterInsideTheDeadbandMovesNothing) {
  // Arrivals already margin + [0, 150 us) before their SYNC: the quantile stays inside the 200 us deadband.
  SyncPhaseLockOptions o;
  const LockRun r = simulate(kT - o.margin_ns - 150'000 + kT, 300, 150'000, 0, o);
  EXPECT_EQ(r.lock.moves(), 0u);
  for (int64_t p : r.periods) EXPECT_EQ(p, kT);
}

TEST(SyncPhaseLock, RejectsBadOptions) {
  EXPECT_THROW(SyncPhaseLock(0), std::invalid_argument);
  auto with = [](auto f) {
    SyncPhaseLockOptions o;
    f(o);
    return o;
  };
  EXPECT_THROW(SyncPhaseLock(kT, with([](auto& o) { o.margin_ns = 5 * kMs; })), std::invalid_argument);
  EXPECT_THROW(SyncPhaseLock(kT, with([](auto& o) { o.miss_fraction = 1.0; })), std::invalid_argument);
  EXPECT_THROW(SyncPhaseLock(kT, with([](auto& o) { o.window = 0; })), std::invalid_argument);
  EXPECT_THROW(SyncPhaseLock(kT, with([](auto& o) { o.max_slew_ns = 0; })), std::invalid_argument);
  EXPECT_THROW(SyncPhaseLock(kT, with([](auto& o) { o.deadband_ns = -1; })), std::invalid_argument);
  SyncPhaseLock idle(kT);
  EXPECT_EQ(idle.correction(), 0) << "no command, no move";
}

}  // namespace
}  // namespace hil::can
