#pragma once
// SYNC phase lock: a periodic gateway's SYNC grid (its own clock, TickSchedule) aligned with the commands'
// arrival (docs/actuator_gw.md, "SYNC phase lock").
//
// In periodic mode the gateway is the bus's SYNC producer with a clock of its own, and the controller's
// commands arrive at some phase of its period. With a free grid that phase is arbitrary: a command that
// arrives just after a SYNC waits almost a whole period for the next one, so the loop's delay is one or two
// periods depending on where two free-running clocks happen to stand (the cause of most of the spread between
// real-time runs). Test stands do what fieldbus masters do with a controller's cycle (EtherCAT distributed
// clocks, a CANopen SYNC producer slaved to the control task): they move the bus cycle to the controller's.
//
// The lock keeps the arrival offsets of the last `window` commands (time from the arrival to the next SYNC,
// less the margin, wrapped into (-T/2, T/2]) and, after each SYNC, moves the grid by their `miss_fraction`
// quantile: then that fraction of the commands arrive less than `margin` before their SYNC, the rest in time.
// A move is at most max_slew_ns per period (the cylinders see the SYNC period change by at most that), and
// one smaller than the deadband is not made (no chasing of jitter). Pure: the caller gives the times.
#include <cstddef>
#include <cstdint>
#include <deque>

namespace hil::can {

struct SyncPhaseLockOptions {
  int64_t margin_ns = 1'000'000;     // wanted time from a command's arrival to its SYNC
  double miss_fraction = 0.1;        // fraction of commands allowed to arrive later than that
  std::size_t window = 16;           // commands the quantile is taken over
  int64_t max_slew_ns = 500'000;     // largest move of the grid per period
  int64_t deadband_ns = 200'000;     // smaller moves are not made
};

class SyncPhaseLock final {
 public:
  // Throws std::invalid_argument for a period <= 0 or options out of range (margin not in [0, T/2),
  // miss_fraction not in [0, 1), window 0, slew <= 0 or >= T/2, deadband < 0).
  SyncPhaseLock(int64_t period_ns, SyncPhaseLockOptions options = {});

  // A new command arrived at arrival_ns; next_sync_ns is the grid's next SYNC deadline (> arrival - T).
  void on_command(int64_t arrival_ns, int64_t next_sync_ns);
  // After a SYNC: the move to apply to the grid now (> 0: later, < 0: earlier; 0: none), within
  // +-max_slew_ns. The kept offsets are moved with it.
  int64_t correction();

  std::size_t samples() const { return offsets_.size(); }
  uint64_t moves() const { return moves_; }
  int64_t moved_ns() const { return moved_ns_; }  // sum of all moves
  // The median time from arrival to SYNC over the window (ns; 0 without samples): about margin once locked.
  int64_t median_lead_ns() const;

 private:
  int64_t period_;
  SyncPhaseLockOptions o_;
  std::deque<int64_t> offsets_;  // lead - margin, wrapped into (-T/2, T/2]
  uint64_t moves_ = 0;
  int64_t moved_ns_ = 0;
  int64_t wrap(int64_t v) const;
};

}  // namespace hil::can
