// cylinder_sim: the configured hydraulic cylinders as CANopen nodes on SocketCAN interfaces.
//
//   cylinder_sim --building deploy/buildings/paper-6storey.toml [--interface vcan0] [--no-dds]
//   (--config is the same option under its old name; docs/actuator_gw.md)
//
// Every cylinder of the configuration (a building file or a cylinder file, actuator_gw/can_config.hpp) on
// the selected interfaces becomes a CylinderNode (actuator_gw/cylinder_node.hpp): boot-up heartbeat,
// NMT, RPDO1 in, TPDO1 out on every SYNC (one control period of force dynamics per SYNC, so it runs in
// lockstep with whoever sends SYNC), heartbeat, EMCY.
// Faults arrive as FaultCommand on system/fault (target and kind: actuator_gw/cylinder_faults.hpp);
//   duration_s > 0 clears the fault again after that many seconds (wall clock); 0 keeps it.
// Health events (source "cylinder_sim", host-clock stamps) on system/health say what was injected or rejected;
// the participant, signals, --rt-priority and --dds-profiles are hil::dds::Process's (idl/process_startup.hpp).
// Logs go to stderr (SPDLOG_LEVEL honoured). Runs until SIGINT/SIGTERM (or --duration-s), then exits 0.
// Stroke is not simulated: TPDO1 reports --stroke-m (default 0). Exit codes (idl/registry.hpp): 0 done, 1 a
// runtime error (an interface that cannot be opened, ...), 2 a bad command line or configuration file.
#include <time.h>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <optional>

#include "actuator_gw/can_config.hpp"
#include "actuator_gw/can_process.hpp"
#include "actuator_gw/cylinder_faults.hpp"
#include "actuator_gw/cylinder_node.hpp"
#include "actuator_gw/frame_batch.hpp"
#include "actuator_gw/health_codes.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"

namespace {

double monotonic_s() {
  struct timespec ts;
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct SimNode {
  std::unique_ptr<hil::can::CylinderNode> node;
  std::size_t interface_index = 0;
  std::map<hil::can::CylinderFault, double> clear_at_s;  // pending automatic clears
};

// Longest wait for frames: the heartbeat resolution (heartbeats every 100 ms, consumer timeout 350 ms or more).
// Answers to frames and fault commands do not wait for it (a frame or a FaultCommand, through the reader's
// eventfd, ends the wait); 20 ms because an idle wake-up costs two system calls, ~0.2 ms in the user-mode
// guest, which the gateway on the same CPU needs.
constexpr int64_t kPollNs = 20'000'000;

}  // namespace

int main(int argc, char** argv) {
  hil::init_logging("cylinder_sim");
  CLI::App app{"cylinder_sim: simulated hydraulic cylinders as CANopen nodes (see docs/actuator_gw.md)"};
  std::string config_path;
  std::vector<std::string> only_interfaces;
  std::optional<double> period_s, tau_s, rate_limit;
  double stroke_m = 0.0;
  double duration_s = 0.0;
  bool no_dds = false;
  uint32_t rpdo_timeout_syncs = hil::can::CylinderNodeConfig::kDefaultRpdoTimeoutSyncs;
  hil::can::add_building_option(app, config_path);
  app.add_option("--interface", only_interfaces, "simulate only the cylinders on these interfaces");
  app.add_option("--period-s", period_s, "control period advanced per SYNC (default: the file's, else 0.01)");
  app.add_option("--time-constant-s", tau_s, "force time constant of every cylinder (default 0.005)");
  app.add_option("--rate-limit-N-per-s", rate_limit, "force rate limit of every cylinder (default 2e7)");
  app.add_option("--stroke-m", stroke_m, "stroke reported in TPDO1 (stroke is not simulated)");
  app.add_option("--rpdo-timeout-syncs", rpdo_timeout_syncs, "node-side watchdog, SYNCs without RPDO (0: off)");
  app.add_option("--duration-s", duration_s, "exit after this many seconds (0: run until a signal)");
  app.add_flag("--no-dds", no_dds, "no DDS (no fault commands, no health events)");
  hil::dds::ProcessOptions process_options;  // --dds-profiles, --rt-priority
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  return hil::dds::run_process("cylinder_sim", [&] {
    const hil::can::CanConfig config = hil::can::load_can_config(config_path);  // bad file: exit 2
    std::vector<std::string> interfaces;
    for (const auto& i : config.interfaces())
      if (only_interfaces.empty() || std::find(only_interfaces.begin(), only_interfaces.end(), i) != only_interfaces.end())
        interfaces.push_back(i);
    if (interfaces.empty()) throw std::runtime_error("no configured cylinder sits on the interfaces given by --interface");
    hil::can::SocketCanTransport bus(interfaces);

    std::vector<SimNode> nodes;
    const double now0 = monotonic_s();
    for (const auto& spec : config.cylinders) {
      const auto index = bus.index_of(spec.interface);
      if (!index) continue;
      hil::can::CylinderNodeConfig nc;
      nc.name = spec.name;
      nc.node_id = static_cast<uint8_t>(spec.node_id);
      nc.dynamics = spec.dynamics;
      if (tau_s) nc.dynamics.time_constant_s = *tau_s;
      if (rate_limit) nc.dynamics.rate_limit_N_per_s = *rate_limit;
      nc.control_period_s = period_s.value_or(config.control_period_s.value_or(hil::can::CanConfig::kDefaultControlPeriod_s));
      nc.heartbeat_period_s = config.heartbeat_period_s;
      nc.rpdo_timeout_syncs = rpdo_timeout_syncs;
      SimNode n;
      n.node = std::make_unique<hil::can::CylinderNode>(nc);
      n.node->set_stroke_m(stroke_m);
      n.interface_index = *index;
      nodes.push_back(std::move(n));
    }

    // --no-dds: no participant (the signals still stop the run); else the Process with its health reporter.
    std::unique_ptr<hil::dds::Process> process;
    std::unique_ptr<hil::dds::Reader<hil::msg::FaultCommand>> faults;
    if (no_dds) {
      hil::dds::install_stop_signals();
    } else {
      process = std::make_unique<hil::dds::Process>("cylinder_sim", process_options);
      faults = std::make_unique<hil::dds::Reader<hil::msg::FaultCommand>>(process->participant(), hil::dds::topics::kFault);
      bus.add_wake_fd(faults->data_available_fd());
    }
    auto publish = [&](hil::can::HealthSeverity sev, uint32_t code, const std::string& text) {
      const hil::msg::HealthEvent e = hil::dds::health_event(
          static_cast<uint64_t>(hil::can::SocketCanTransport::realtime_now_ns()), "cylinder_sim",
          static_cast<hil::msg::Severity>(sev), code, text);
      if (process)
        process->publish_health(e);  // written and logged
      else
        hil::dds::log_health(e);
    };
    // Every frame of one loop iteration (answers to received frames, heartbeats, fault frames) goes into one
    // batch and out with one sendmmsg per interface, in order, at the end of the iteration.
    hil::can::FrameBatch batch(bus.size());
    auto send_all = [&](std::size_t iface, const std::vector<hil::can::CanFrame>& frames) { batch.add(iface, frames); };
    std::vector<hil::can::TxStats> tx_reported(bus.size());
    double last_tx_report_s = -1e9;
    auto send_batch = [&](double now_s) {
      batch.flush([&](std::size_t i, const std::vector<hil::can::CanFrame>& frames) {
        hil::can::TransportError err;
        const std::size_t sent = bus.send_batch(i, frames, &err);
        if (sent < frames.size() && now_s - last_tx_report_s >= 1.0) {  // at most one warning per second
          last_tx_report_s = now_s;
          const auto& t = bus.tx_stats(i);
          spdlog::warn("{} (totals: {} ENOBUFS, {} EAGAIN, {} other dropped, {} sent)", err.text, t.dropped_enobufs,
                       t.dropped_eagain, t.dropped_other, t.sent);
        }
        return sent;
      });
    };

    for (auto& n : nodes) send_all(n.interface_index, n.node->power_on(now0));
    send_batch(now0);
    publish(hil::can::HealthSeverity::kInfo, hil::can::health::kStarted,
            "cylinder_sim started: " + std::to_string(nodes.size()) + " cylinders on " + std::to_string(bus.size()) +
                " interface(s)");

    // A FaultCommand (actuator_gw/cylinder_faults.hpp says whose and what) applied to the nodes.
    std::vector<std::string> names;
    for (const auto& n : nodes) names.push_back(n.node->config().name);
    auto apply_fault = [&](const hil::msg::FaultCommand& cmd) {
      using Verdict = hil::can::CylinderFaultRequest::Verdict;
      const auto r = hil::can::resolve_cylinder_fault(cmd.target(), cmd.kind(), names);
      if (r.verdict == Verdict::kNotOurs) return;  // a fault for another process
      if (r.verdict == Verdict::kRejected) {
        publish(hil::can::HealthSeverity::kWarning, hil::can::health::kFaultCommandRejected, r.rejection);
        return;
      }
      for (const std::size_t i : r.cylinders) {
        SimNode* n = &nodes[i];
        if (r.clear) {
          for (const auto& [name, k] : hil::can::cylinder_fault_kinds())
            send_all(n->interface_index, n->node->set_fault(k, false));
          n->clear_at_s.clear();
        } else {
          send_all(n->interface_index, n->node->set_fault(r.fault, true));
          if (cmd.duration_s() > 0.0) n->clear_at_s[r.fault] = monotonic_s() + cmd.duration_s();
        }
        publish(r.clear ? hil::can::HealthSeverity::kInfo : hil::can::HealthSeverity::kWarning,
                r.clear ? hil::can::health::kFaultCleared : hil::can::health::kFaultInjected,
                n->node->config().name + ": fault " + cmd.kind() +
                    (cmd.duration_s() > 0.0 ? " for " + std::to_string(cmd.duration_s()) + " s" : ""));
      }
    };

    const double t_end = duration_s > 0.0 ? monotonic_s() + duration_s : 0.0;
    std::vector<hil::can::TransportError> errors;
    double now = monotonic_s();
    while (!hil::dds::stop_requested()) {
      if (t_end > 0.0 && now >= t_end) break;
      errors.clear();
      const auto received = bus.receive(kPollNs, &errors);
      now = monotonic_s();  // one clock read per iteration (a system call costs ~100 us in the user-mode guest)
      for (const auto& rf : received)
        for (auto& n : nodes)
          if (n.interface_index == rf.interface_index) send_all(n.interface_index, n.node->receive(rf.frame));
      for (const auto& e : errors) spdlog::warn("{}", e.text);
      if (!errors.empty()) bus.maintain();
      for (auto& n : nodes) {
        send_all(n.interface_index, n.node->poll(now));
        for (auto it = n.clear_at_s.begin(); it != n.clear_at_s.end();) {
          if (now >= it->second) {
            send_all(n.interface_index, n.node->set_fault(it->first, false));
            publish(hil::can::HealthSeverity::kInfo, hil::can::health::kFaultCleared,
                    n.node->config().name + ": fault duration over, cleared");
            it = n.clear_at_s.erase(it);
          } else {
            ++it;
          }
        }
      }
      if (faults) {
        hil::msg::FaultCommand cmd;
        while (faults->take(cmd)) apply_fault(cmd);
      }
      send_batch(now);
    }
    spdlog::info("cylinder_sim: stopped");
    if (process) process->finish_without_event("", false, std::chrono::milliseconds(500));  // system/health flushed
    return 0;
  });
}
