#include "actuator_gw/gateway_report.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include <spdlog/fmt/fmt.h>  // spdlog's fmt

namespace hil::can {

std::string to_json(const GatewayCounters& c) {
  std::string tx;
  for (std::size_t i = 0; i < c.tx.size(); ++i) {
    const auto& t = c.tx[i];
    tx += fmt::format(
        "{}{{\"interface\": \"{}\", \"sent\": {}, \"dropped_enobufs\": {}, \"dropped_eagain\": {}, "
        "\"dropped_other\": {}, \"txqueuelen\": {}, \"txqueuelen_at_open\": {}}}",
        i == 0 ? "" : ", ", t.interface, t.sent, t.dropped_enobufs, t.dropped_eagain, t.dropped_other, t.txqueuelen,
        t.txqueuelen_at_open);
  }
  return fmt::format(
      "{{\"commands\": {}, \"frames_sent\": {}, \"frames_dropped\": {}, \"frames_received\": {}, "
      "\"frames_rejected\": {}, \"commands_dropped_at_recovery\": {}, \"syncs\": {}, \"states\": {}, "
      "\"health_events\": {}, \"bus_load_percent\": {:.3f}, \"ticks\": {}, \"periods_missed\": {}, "
      "\"tick_late_mean_us\": {:.1f}, \"tick_late_max_us\": {:.1f}, \"period_ns\": {}, "
      "\"tick_grid_realtime_ns\": {}, \"tx\": [{}]}}",
      c.commands, c.frames_sent, c.frames_dropped, c.frames_received, c.frames_rejected,
      c.commands_dropped_at_recovery, c.syncs, c.states, c.health_events, c.bus_load_percent, c.ticks,
      c.periods_missed, c.tick_late_mean_us, c.tick_late_max_us, c.period_ns, c.tick_grid_realtime_ns, tx);
}

bool write_rpdo_log(const std::string& path, const std::vector<RpdoSent>& rows, std::string* error) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) {
    if (error) *error = std::strerror(errno);
    return false;
  }
  std::fprintf(f, "stamp_ns,seq,sent_realtime_ns\n");
  for (const auto& r : rows)
    std::fprintf(f, "%llu,%llu,%lld\n", static_cast<unsigned long long>(r.stamp_ns),
                 static_cast<unsigned long long>(r.seq), static_cast<long long>(r.sent_realtime_ns));
  if (std::fclose(f) != 0) {
    if (error) *error = std::strerror(errno);
    return false;
  }
  return true;
}

}  // namespace hil::can
