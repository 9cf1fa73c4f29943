#pragma once
// What actuator_gw writes at the end of a CAN-mode run (docs/actuator_gw.md): the --json counters (one object,
// the last line of stdout; bench_gateway and the tests read it) and the --rpdo-log CSV (per command, when the
// first RPDO set carrying it went onto the bus; deploy/launcher/hil/report.py's end-to-end latency). Pure
// formatting; tested in tests/actuator_gw/can_process_test.cpp.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "idl/loop_timing.hpp"

namespace hil::can {

struct GatewayCounters {
  struct Tx {  // per interface: SocketCanTransport's TxStats and TxQueueInfo
    std::string interface;
    uint64_t sent = 0, dropped_enobufs = 0, dropped_eagain = 0, dropped_other = 0;
    int txqueuelen = -1, txqueuelen_at_open = -1;
  };
  uint64_t commands = 0, frames_sent = 0, frames_dropped = 0, frames_received = 0, frames_rejected = 0;
  uint64_t commands_dropped_at_recovery = 0, syncs = 0, states = 0, health_events = 0;
  uint64_t planned_input_periods = 0;  // SYNC periods on a planned input (the next command late; Gateway)
  double bus_load_percent = 0.0;  // of the first interface
  uint64_t ticks = 0, periods_missed = 0;
  double tick_late_mean_us = 0.0, tick_late_max_us = 0.0;
  int64_t period_ns = 0, tick_grid_realtime_ns = 0;  // the tick grid: CLOCK_REALTIME of the first deadline
  // SYNC phase lock (periodic mode): moves of the grid, their sum, the median arrival -> SYNC at the end.
  uint64_t sync_phase_moves = 0;
  double sync_phase_moved_us = 0.0, sync_lead_median_us = 0.0;
  // GatewayIo::command_clock_delta_min_ns (null in the JSON when no command came): with plant_sim's
  // input_clock_delta_min_ns the report puts this host's CLOCK_REALTIME (the --rpdo-log times) on the plant's.
  std::optional<int64_t> command_clock_delta_min_ns;
  hil::LoopTiming timing;  // where a late SYNC comes from (periodic mode; idl/loop_timing.hpp)
  std::vector<Tx> tx;
};
// {"commands":N,...,"tx":[{"interface":"vcan0",...}]} (hil::Json, idl/json.hpp: one compact line): the keys
// in this order, bus load rounded to 3 decimals, tick lateness in us to 1.
std::string to_json(const GatewayCounters& c);

struct RpdoSent {
  uint64_t stamp_ns = 0, seq = 0;
  int64_t sent_realtime_ns = 0;
  // The command's way here (CLOCK_REALTIME ns, 0: unknown): the mpc wrote it (its host's clock), this host's
  // DDS receive thread got it, the gateway's loop took it (CommandSample).
  int64_t source_realtime_ns = 0, reception_realtime_ns = 0, taken_realtime_ns = 0;
};
// The CSV "stamp_ns,seq,sent_realtime_ns,source_realtime_ns,reception_realtime_ns,taken_realtime_ns", one row
// per command; false (and why in `error`) when the file cannot be written.
bool write_rpdo_log(const std::string& path, const std::vector<RpdoSent>& rows, std::string* error);

}  // namespace hil::can
