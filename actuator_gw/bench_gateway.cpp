// bench_gateway: latency from an ActuatorCommand sample to its frames on the CAN bus, and the bus load at
// the default control rate, with the real actuator_gw and cylinder_sim processes on a real vcan.
//
//   deploy/vcan-run build/bin/bench_gateway [--config deploy/buildings/paper-6storey.toml] [--samples 300]
//
// The bench is the mpc stand-in: it publishes ActuatorCommand every control period and listens on the bus
// with its own raw socket (kernel receive timestamps, SO_TIMESTAMPNS, CLOCK_REALTIME). Each sample carries
// a distinct setpoint for the first cylinder, so its RPDO1 identifies the sample; the latency of a sample is
// the kernel receive time of the SYNC that closes the sample's frames minus the time just before the DDS
// write. Two phases, each with a fresh actuator_gw:
//   lockstep (--lockstep: RPDOs + SYNC sent as soon as the sample arrives; the bench sends the next sample
//     when this one is on the bus, at most at the control rate): latency_median_us, latency_p99_us
//   periodic (SYNC every control period; includes waiting for the next tick, up to one period):
//     periodic_latency_median_us, periodic_latency_p99_us, and bus_load_percent on the first interface:
//     bits of every frame seen (nominal size with worst-case stuffing, can_frame.hpp) / (bit rate x time);
//     periodic_sync_rate_hz = (SYNCs - 1) / (last SYNC - first SYNC) on the bus; with actuator_gw's tick grid
//     (its --json: tick_grid_realtime_ns, period_ns) every SYNC has its deadline, giving
//     periodic_sync_late_* (deadline -> SYNC on the bus) and periodic_gateway_latency_* (command -> its SYNC
//     on the bus without the wait for the tick: SYNC - max(command written, deadline)). The gateway runs with
//     --sync-phase-lock off here: the phase lock moves the grid towards the commands, and the deadlines
//     from the grid it printed at the start would no longer be those of its SYNCs.
// Prints one JSON object as its last line.
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "idl/cli_parse.hpp"
#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/can_config.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/child_process.hpp"
#include "idl/dds.hpp"
#include "idl/json.hpp"

namespace {

using namespace std::chrono_literals;

struct PhaseResult {
  std::vector<double> latency_us;
  std::vector<double> gateway_latency_us;  // periodic: SYNC on the bus - max(command written, its tick's deadline)
  std::vector<double> sync_late_us;        // periodic: SYNC on the bus - its tick's deadline
  double sync_rate_hz = NAN;               // (SYNCs - 1) / (last SYNC - first SYNC), kernel rx times
  std::string gateway_json;                // actuator_gw's --json line
  double bus_load_percent = 0.0;
  std::size_t frames = 0;
  std::size_t syncs = 0;
  double seconds = 0.0;
};

// The bus load the protocol needs on the first interface at the control rate: per period one RPDO1 per
// cylinder, one SYNC and one TPDO1 per cylinder, plus the heartbeats.
double nominal_bus_load_percent(const hil::can::CanConfig& config, double period_s) {
  const std::string first = config.interfaces().at(0);
  double n = 0;
  for (const auto& c : config.cylinders) n += c.interface == first ? 1 : 0;
  const double per_period = n * hil::can::frame_bits_on_wire(hil::can::encode(hil::can::Rpdo{})) +
                            hil::can::frame_bits_on_wire(hil::can::encode(hil::can::Sync{1})) +
                            n * hil::can::frame_bits_on_wire(hil::can::encode(hil::can::Tpdo{}));
  const double heartbeat = n * hil::can::frame_bits_on_wire(hil::can::encode(hil::can::Heartbeat{})) /
                           config.heartbeat_period_s;
  return 100.0 * (per_period / period_s + heartbeat) / config.bitrate_bps;
}

// A figure to DECIMALS decimals, as "%.*f" printed it (idl/json.hpp); no value (NaN) is null in the JSON.
double json_number(double v, int decimals = 1) { return hil::json::rounded(v, decimals); }

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double frac = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1.0 - frac) + v[i + 1] * frac : v[i];
}

// The integer member KEY of a JSON line (actuator_gw's --json), if the line parses and has one.
std::optional<long long> json_integer(const std::string& line, const std::string& key) {
  const hil::Json j = hil::Json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains(key) || !j[key].is_number_integer()) return std::nullopt;
  return j[key].get<long long>();
}

// The last line of a process's output that starts with '{'.
std::string last_json_line(const std::string& output) {
  std::string found;
  std::size_t start = 0;
  while (start < output.size()) {
    const std::size_t end = output.find('\n', start);
    const std::string line = output.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!line.empty() && line[0] == '{') found = line;
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return found;
}

std::string self_dir() {
  std::error_code ec;
  const auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("build/bin") : p.parent_path().string();
}

// The rig's priorities for the two children (docs/rig-guest.md, "Priorities inside the guest"), with the
// meaning their --rt-priority / --dds-rt-priority have (hil::dds::ProcessOptions): both loops at rt_priority
// (0: normal scheduling), the gateway's DDS threads at dds_rt_priority once its loop starts (-1: inherited, 0:
// normal scheduling).
struct RigPriorities {
  int rt_priority = 0, dds_rt_priority = -1;
};

PhaseResult run_phase(const hil::can::CanConfig& config, const std::string& config_path, bool lockstep,
                      int samples, int warmup, double period_s, int domain, const RigPriorities& rig) {
  PhaseResult result;
  const std::string bin = self_dir();
  const std::map<std::string, std::string> env = {{"HIL_DOMAIN_ID", std::to_string(domain)}};
  // Children before the DDS participant: fork() of a large process is slow in user-mode-linux.
  std::vector<std::string> sim_args = {bin + "/cylinder_sim", "--config", config_path, "--no-dds"};
  std::vector<std::string> gw_args = {bin + "/actuator_gw", "--config", config_path, "--period-s",
                                      std::to_string(period_s), "--heartbeat-timeout-s", "5", "--json"};
  if (rig.rt_priority > 0) {
    for (auto* args : {&sim_args, &gw_args}) {
      args->push_back("--rt-priority");
      args->push_back(std::to_string(rig.rt_priority));
    }
  }
  if (rig.dds_rt_priority >= 0) {
    gw_args.push_back("--dds-rt-priority");
    gw_args.push_back(std::to_string(rig.dds_rt_priority));
  }
  hil::proc::ChildProcess sim(sim_args, env);
  if (lockstep) {
    gw_args.push_back("--lockstep");
  } else {
    gw_args.push_back("--sync-phase-lock");
    gw_args.push_back("off");
  }
  hil::proc::ChildProcess gw(gw_args, env);

  const std::vector<std::string> interfaces = config.interfaces();
  hil::can::SocketCanTransport bus(interfaces);
  ::setenv("HIL_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  hil::dds::Participant participant("bench_gateway");
  hil::dds::Writer<hil::msg::ActuatorCommand> commands(participant, hil::dds::topics::kCommand);
  if (!commands.wait_for_readers(1, 60s)) throw std::runtime_error("actuator_gw did not match mpc/command:\n" + gw.output());
  // Wait until every node of the first interface reports NMT operational in its heartbeat (booted and
  // started by the gateway), so that start-up does not count as latency.
  {
    std::set<int> operational;
    std::size_t expected = 0;
    for (const auto& c : config.cylinders) expected += c.interface == interfaces[0] ? 1 : 0;
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (operational.size() < expected && std::chrono::steady_clock::now() < deadline) {
      for (const auto& rf : bus.receive(10'000'000)) {
        const auto d = hil::can::decode(rf.frame);
        if (rf.interface_index != 0 || !d.ok()) continue;
        if (const auto* h = std::get_if<hil::can::Heartbeat>(&*d.message); h && h->state == hil::can::NmtState::kOperational)
          operational.insert(h->node_id);
      }
    }
    if (operational.size() < expected)
      throw std::runtime_error("only " + std::to_string(operational.size()) + " of " + std::to_string(expected) +
                               " nodes became operational:\n" + gw.output());
  }

  const std::size_t n = config.cylinders.size();
  const uint8_t first_node = static_cast<uint8_t>(config.cylinders[0].node_id);
  const int64_t period_ns = static_cast<int64_t>(std::llround(period_s * 1e9));
  constexpr int32_t kBaseForce_N = 1000;
  std::map<int32_t, int64_t> sent_ns;    // setpoint of cylinder 0 -> realtime before write
  std::map<int32_t, int64_t> closed_ns;  // setpoint -> rx time of the SYNC that followed its RPDO1
  std::optional<int32_t> open_setpoint;
  uint64_t bits = 0;
  int64_t first_rx = 0, last_rx = 0;
  int64_t first_sync_rx = 0, last_sync_rx = 0;
  std::vector<int64_t> sync_rx;                      // every SYNC's kernel rx time
  uint64_t stamp = 0;

  auto handle = [&](const hil::can::ReceivedFrame& rf) {
    if (rf.interface_index != 0) return;
    if (first_rx == 0) first_rx = rf.rx_stamp_ns;
    last_rx = rf.rx_stamp_ns;
    bits += hil::can::frame_bits_on_wire(rf.frame);
    ++result.frames;
    const auto d = hil::can::decode(rf.frame);
    if (!d.ok()) return;
    if (const auto* p = std::get_if<hil::can::Rpdo>(&*d.message); p && p->node_id == first_node && !p->control.hold) {
      if (sent_ns.count(p->force_setpoint_N) && !closed_ns.count(p->force_setpoint_N)) open_setpoint = p->force_setpoint_N;
    } else if (std::holds_alternative<hil::can::Sync>(*d.message)) {
      ++result.syncs;
      if (first_sync_rx == 0) first_sync_rx = rf.rx_stamp_ns;
      last_sync_rx = rf.rx_stamp_ns;
      sync_rx.push_back(rf.rx_stamp_ns);
      if (open_setpoint) closed_ns[*open_setpoint] = rf.rx_stamp_ns;
      open_setpoint.reset();
    }
  };

  auto next = std::chrono::steady_clock::now();
  for (int k = 0; k < samples; ++k) {
    const int32_t setpoint = kBaseForce_N + k;
    hil::msg::ActuatorCommand c;
    stamp += static_cast<uint64_t>(period_ns);
    c.stamp_ns(stamp);
    c.seq(static_cast<uint64_t>(k));
    std::vector<double> f(n, 0.0);
    f[0] = setpoint;
    for (std::size_t i = 1; i < n; ++i) f[i] = 100.0 * static_cast<double>(i);
    c.force_N(f);
    c.valid_until_ns(stamp + 5 * static_cast<uint64_t>(period_ns));
    sent_ns[setpoint] = hil::can::SocketCanTransport::realtime_now_ns();
    commands.write(c);
    next += std::chrono::nanoseconds(period_ns);
    if (lockstep) {
      // Like plant_sim in lockstep: the next sample only after this one is on the bus (or a timeout), so
      // that a slow guest measures latency, not a growing queue.
      const auto give_up = std::chrono::steady_clock::now() + 1s;
      while (!closed_ns.count(setpoint) && std::chrono::steady_clock::now() < give_up)
        for (const auto& rf : bus.receive(1'000'000)) handle(rf);
      while (std::chrono::steady_clock::now() < next)
        for (const auto& rf : bus.receive(1'000'000)) handle(rf);
      if (std::chrono::steady_clock::now() > next) next = std::chrono::steady_clock::now();
      continue;
    }
    // One clock read per wake-up: system calls are what the user-mode guest is slow at, and this bench runs on
    // the same CPU as the gateway it measures.
    for (auto t = std::chrono::steady_clock::now(); t < next; t = std::chrono::steady_clock::now()) {
      const auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(next - t);
      for (const auto& rf : bus.receive(left.count())) handle(rf);
    }
  }
  const auto drain_end = std::chrono::steady_clock::now() + 200ms;
  while (std::chrono::steady_clock::now() < drain_end)
    for (const auto& rf : bus.receive(10'000'000)) handle(rf);

  for (const auto& [setpoint, t_bus] : closed_ns) {
    const auto it = sent_ns.find(setpoint);
    if (setpoint - kBaseForce_N < warmup) continue;
    if (it != sent_ns.end() && t_bus >= it->second) result.latency_us.push_back(1e-3 * static_cast<double>(t_bus - it->second));
  }
  result.seconds = 1e-9 * static_cast<double>(last_rx - first_rx);
  // The rate between the first and the last SYNC seen (N SYNCs span N - 1 periods; counting the frames
  // before the first and after the last SYNC, as the bus load does, would bias it by a few tenths of a %).
  if (result.syncs > 1 && last_sync_rx > first_sync_rx)
    result.sync_rate_hz = static_cast<double>(result.syncs - 1) / (1e-9 * static_cast<double>(last_sync_rx - first_sync_rx));
  if (last_rx > first_rx)
    result.bus_load_percent = 100.0 * static_cast<double>(bits) / (config.bitrate_bps * 1e-9 * static_cast<double>(last_rx - first_rx));
  gw.signal(SIGTERM);
  sim.signal(SIGTERM);
  gw.wait(5s);
  sim.wait(5s);
  // Periodic: actuator_gw's --json gives its tick grid (CLOCK_REALTIME of the first deadline and the period),
  // so every SYNC on the bus has a deadline: the latest grid point at or before it. (An actuator_gw without
  // these keys, as before the absolute deadlines, gives no such figures.)
  result.gateway_json = last_json_line(gw.output());
  const auto grid = json_integer(result.gateway_json, "tick_grid_realtime_ns");
  const auto grid_period = json_integer(result.gateway_json, "period_ns");
  if (!lockstep && grid && grid_period && *grid_period > 0) {
    const int64_t g0 = static_cast<int64_t>(*grid), gp = static_cast<int64_t>(*grid_period);
    auto deadline_of = [&](int64_t t) -> int64_t {
      const int64_t k = (t - g0) / gp;
      return g0 + (t >= g0 ? k : k - 1) * gp;
    };
    for (const int64_t t : sync_rx) result.sync_late_us.push_back(1e-3 * static_cast<double>(t - deadline_of(t)));
    for (const auto& [setpoint, t_bus] : closed_ns) {
      const auto it = sent_ns.find(setpoint);
      if (setpoint - kBaseForce_N < warmup || it == sent_ns.end() || t_bus < it->second) continue;
      result.gateway_latency_us.push_back(1e-3 * static_cast<double>(t_bus - std::max<int64_t>(it->second, deadline_of(t_bus))));
    }
  }
  if (std::getenv("BENCH_GATEWAY_VERBOSE") || result.latency_us.empty()) {
    const std::string log = gw.output();
    std::fprintf(stderr, "no sample reached the bus; actuator_gw said:\n%s\n",
                 log.substr(log.size() > 4000 ? log.size() - 4000 : 0).c_str());
  }
  return result;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_gateway: command-to-bus latency and bus load of actuator_gw (run under deploy/vcan-run)"};
  std::string config_path = "deploy/buildings/paper-6storey.toml";
  int samples = 300;
  int warmup = 20;
  double period_s = hil::can::CanConfig::kDefaultControlPeriod_s;
  app.add_option("--config", config_path, "building file or cylinder file");
  app.add_option("--samples", samples, "command samples per phase");
  app.add_option("--warmup", warmup, "first samples of each phase not counted");
  app.add_option("--period-s", period_s, "control period");
  RigPriorities rig;
  app.add_option("--rt-priority", rig.rt_priority,
                 "SCHED_FIFO priority of actuator_gw's and cylinder_sim's loops, as on the rig (0: normal)")
      ->check(CLI::Range(0, 99));
  app.add_option("--dds-rt-priority", rig.dds_rt_priority,
                 "actuator_gw's --dds-rt-priority: its DDS threads once its loop runs (-1: inherited, 0: normal)")
      ->check(CLI::Range(-1, 99));
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  try {
    const hil::can::CanConfig config = hil::can::load_can_config(config_path);
    const int domain = 1 + static_cast<int>(::getpid() % 200);
    const PhaseResult lock = run_phase(config, config_path, true, samples, warmup, period_s, domain, rig);
    const PhaseResult periodic = run_phase(config, config_path, false, samples, warmup, period_s, domain, rig);
    std::fprintf(stderr, "lockstep: %zu of %d samples on the bus, %zu frames; periodic: %zu samples, %zu frames\n",
                 lock.latency_us.size(), samples, lock.frames, periodic.latency_us.size(), periodic.frames);
    hil::Json j;
    j["cylinders"] = config.cylinders.size();
    j["interfaces"] = config.interfaces().size();
    j["control_period_s"] = hil::json::significant(period_s, 6);
    j["samples"] = samples;
    j["lockstep_samples_measured"] = lock.latency_us.size();
    j["periodic_samples_measured"] = periodic.latency_us.size();
    j["latency_median_us"] = json_number(percentile(lock.latency_us, 0.5));
    j["latency_p99_us"] = json_number(percentile(lock.latency_us, 0.99));
    j["periodic_latency_median_us"] = json_number(percentile(periodic.latency_us, 0.5));
    j["periodic_latency_p99_us"] = json_number(percentile(periodic.latency_us, 0.99));
    j["bus_load_percent"] = json_number(periodic.bus_load_percent, 2);
    j["bus_load_nominal_percent"] = json_number(nominal_bus_load_percent(config, period_s), 2);
    j["periodic_sync_rate_hz"] = json_number(periodic.sync_rate_hz, 2);
    j["periodic_gateway_latency_median_us"] = json_number(percentile(periodic.gateway_latency_us, 0.5));
    j["periodic_gateway_latency_p99_us"] = json_number(percentile(periodic.gateway_latency_us, 0.99));
    j["periodic_sync_late_median_us"] = json_number(percentile(periodic.sync_late_us, 0.5));
    j["periodic_sync_late_p99_us"] = json_number(percentile(periodic.sync_late_us, 0.99));
    j["bitrate_bps"] = json_number(config.bitrate_bps, 0);
    j["rt_priority"] = rig.rt_priority;
    j["dds_rt_priority"] = rig.dds_rt_priority;
    std::printf("%s\n", hil::json::dump(j).c_str());
    std::fprintf(stderr, "actuator_gw (lockstep): %s\nactuator_gw (periodic): %s\n", lock.gateway_json.c_str(),
                 periodic.gateway_json.c_str());
    return lock.latency_us.empty() ? 1 : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_gateway: %s\n", e.what());
    return 1;
  }
}
