// bench_timer: the machine's own timing floor for the real-time loop. plant_sim's pacer (MonotonicPacer:
// absolute clock_nanosleep on CLOCK_MONOTONIC) wakes at every sensor frame (1 kHz by default) and does
// nothing else; the lateness of each wake-up is what any real-time process here gets at best. The soak
// benchmark's deadline misses are judged against this baseline (docs/realtime.md, "Soak benchmark"): a stall that the
// empty loop sees too comes from the machine (a virtual CPU descheduled by its host), not from the loop.
//   bench_timer --duration-s 120 --rate-hz 1000 --rt-priority 50
// Prints median, p99, max lateness and the wake-ups later than 1 ms, 5 ms, 10 ms and --deadline-ms; the last
// line is one JSON object ({"bench":"timer",...}; late_events: the first 32 wake-ups later than 5 ms, [[t_s, ms]],
// t_s on CLOCK_REALTIME, idl/loop_timing.hpp). The soak scenario runs it beside the loop at the control
// rate, and hil-launch's report puts it in its Timing table as the machine's floor for the same run.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <vector>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "idl/loop_timing.hpp"
#include "idl/realtime.hpp"
#include "plant_sim/plant_loop.hpp"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }
}  // namespace

// SIGTERM or SIGINT (hil-launch stops the run's processes when the plant's clock ends) ends the loop at the
// next wake-up; the summary covers what was measured until then.
int main(int argc, char** argv) {
  CLI::App app{"bench_timer: lateness of an empty absolute-sleep loop (plant_sim's pacer), the machine's floor"};
  double duration_s = 60.0, rate_hz = 1000.0, deadline_ms = 10.0;
  int rt_priority = 0;
  app.add_option("--duration-s", duration_s, "wall time to run")->check(CLI::Range(0.1, 86400.0))->capture_default_str();
  app.add_option("--rate-hz", rate_hz, "wake-ups per second")->check(CLI::Range(1.0, 100000.0))->capture_default_str();
  app.add_option("--deadline-ms", deadline_ms, "count the wake-ups later than this")->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--rt-priority", rt_priority, hil::rt::kHelp)->check(CLI::Range(0, 99))->capture_default_str();
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  const auto rt = hil::rt::enter_realtime(rt_priority);
  std::fprintf(stderr, "bench_timer: %s; %.0f wake-ups per s for %.1f s\n", rt.message.c_str(), rate_hz, duration_s);

  const auto period_ns = static_cast<uint64_t>(1e9 / rate_hz);
  const auto n = static_cast<uint64_t>(duration_s * rate_hz);
  std::vector<double> late;
  late.reserve(n);
  hil::plant::MonotonicPacer pacer;
  for (uint64_t k = 1; k <= n && !g_stop; ++k) late.push_back(pacer.sleep_until(k * period_ns));
  // The first wake-ups later than 5 ms with their wall clock (CLOCK_REALTIME, from the epoch's), by the rule of
  // actuator_gw's and cylinder_sim's wake_late_events (idl/loop_timing.hpp): to set beside their stalls.
  hil::LoopTiming::Figure stalls;
  for (std::size_t i = 0; i < late.size(); ++i) {
    const auto late_ns = static_cast<int64_t>(std::llround(late[i] * 1e9));
    stalls.note_ns(late_ns, pacer.epoch_realtime_ns() + static_cast<int64_t>((i + 1) * period_ns) + late_ns);
  }
  if (late.empty()) late.push_back(0.0);

  auto count_above = [&](double s) { return std::count_if(late.begin(), late.end(), [s](double x) { return x > s; }); };
  const long over1 = count_above(1e-3), over5 = count_above(5e-3), over10 = count_above(10e-3);
  const long over_deadline = count_above(deadline_ms * 1e-3);
  std::vector<double> sorted = late;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2], p99 = sorted[static_cast<size_t>(0.99 * (sorted.size() - 1))];
  const double max = sorted.back();
  std::printf("wake-ups %zu: lateness median %.3f ms, p99 %.3f ms, max %.3f ms; later than 1 ms: %ld, 5 ms: %ld, "
              "10 ms: %ld, %g ms: %ld\n",
              late.size(), median * 1e3, p99 * 1e3, max * 1e3, over1, over5, over10, deadline_ms, over_deadline);
  // The last line, {"bench":"timer",...}: the launcher's report reads it (deploy/launcher/hil/report.py,
  // machine_floor). Milliseconds to 6 decimals, rates and the deadline to 6 digits, as printf gave them.
  hil::Json j;
  j["bench"] = "timer";
  j["rt_priority"] = rt_priority;
  j["rt_ok"] = rt.ok;
  j["rate_hz"] = hil::json::significant(rate_hz, 6);
  j["wakeups"] = late.size();
  j["median_ms"] = hil::json::rounded(median * 1e3, 6);
  j["p99_ms"] = hil::json::rounded(p99 * 1e3, 6);
  j["max_ms"] = hil::json::rounded(max * 1e3, 6);
  j["over_1ms"] = over1;
  j["over_5ms"] = over5;
  j["over_10ms"] = over10;
  j["deadline_ms"] = hil::json::significant(deadline_ms, 6);
  j["over_deadline"] = over_deadline;
  j["late_events"] = hil::LoopTiming::events_json(stalls);
  std::printf("%s\n", hil::json::dump(j).c_str());
  return 0;
}
