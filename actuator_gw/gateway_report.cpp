#include "actuator_gw/gateway_report.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>

#include "idl/json.hpp"

namespace hil::can {

std::string to_json(const GatewayCounters& c) {
  hil::Json j;
  j["commands"] = c.commands;
  j["frames_sent"] = c.frames_sent;
  j["frames_dropped"] = c.frames_dropped;
  j["frames_received"] = c.frames_received;
  j["frames_rejected"] = c.frames_rejected;
  j["commands_dropped_at_recovery"] = c.commands_dropped_at_recovery;
  j["syncs"] = c.syncs;
  j["planned_input_periods"] = c.planned_input_periods;
  j["states"] = c.states;
  j["health_events"] = c.health_events;
  j["bus_load_percent"] = hil::json::rounded(c.bus_load_percent, 3);
  j["ticks"] = c.ticks;
  j["periods_missed"] = c.periods_missed;
  j["tick_late_mean_us"] = hil::json::rounded(c.tick_late_mean_us, 1);
  j["tick_late_max_us"] = hil::json::rounded(c.tick_late_max_us, 1);
  j["period_ns"] = c.period_ns;
  j["tick_grid_realtime_ns"] = c.tick_grid_realtime_ns;
  j["sync_phase_moves"] = c.sync_phase_moves;
  j["sync_phase_moved_us"] = hil::json::rounded(c.sync_phase_moved_us, 1);
  j["sync_lead_median_us"] = hil::json::rounded(c.sync_lead_median_us, 1);
  if (c.command_clock_delta_min_ns) j["command_clock_delta_min_ns"] = *c.command_clock_delta_min_ns;
  else j["command_clock_delta_min_ns"] = nullptr;
  c.timing.add_to(j);
  j["tx"] = hil::Json::array();
  for (const auto& t : c.tx) {
    hil::Json x;
    x["interface"] = t.interface;
    x["sent"] = t.sent;
    x["dropped_enobufs"] = t.dropped_enobufs;
    x["dropped_eagain"] = t.dropped_eagain;
    x["dropped_other"] = t.dropped_other;
    x["txqueuelen"] = t.txqueuelen;
    x["txqueuelen_at_open"] = t.txqueuelen_at_open;
    j["tx"].push_back(std::move(x));
  }
  return hil::json::dump(j);
}

bool write_rpdo_log(const std::string& path, const std::vector<RpdoSent>& rows, std::string* error) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    if (error) *error = std::strerror(errno);
    return false;
  }
  std::fprintf(f, "stamp_ns,seq,sent_realtime_ns,source_realtime_ns,reception_realtime_ns,taken_realtime_ns\n");
  for (const auto& r : rows)
    std::fprintf(f, "%llu,%llu,%lld,%lld,%lld,%lld\n", static_cast<unsigned long long>(r.stamp_ns),
                 static_cast<unsigned long long>(r.seq), static_cast<long long>(r.sent_realtime_ns),
                 static_cast<long long>(r.source_realtime_ns), static_cast<long long>(r.reception_realtime_ns),
                 static_cast<long long>(r.taken_realtime_ns));
  if (std::fclose(f) != 0) {
    if (error) *error = std::strerror(errno);
    return false;
  }
  return true;
}

}  // namespace hil::can
