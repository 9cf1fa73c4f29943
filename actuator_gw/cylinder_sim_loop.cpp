#include "actuator_gw/cylinder_sim_loop.hpp"

#include <time.h>

#include <algorithm>
#include <stdexcept>
#include <utility>

#include <spdlog/spdlog.h>

#include "idl/json.hpp"

namespace hil::can {

std::string CylinderSimSummary::to_json() const {
  hil::Json j;
  j["cylinders"] = cylinders;
  j["interfaces"] = interfaces;
  j["frames_received"] = frames_received;
  j["frames_sent"] = frames_sent;
  j["frames_dropped"] = frames_dropped;
  j["faults_injected"] = faults_injected;
  j["faults_cleared"] = faults_cleared;
  j["fault_commands_rejected"] = fault_commands_rejected;
  j["health_events"] = health_events;
  timing.add_to(j);
  return hil::json::dump(j);
}

CylinderSimLoop::CylinderSimLoop(const CanConfig& config, CylinderSimOptions options) : options_(std::move(options)) {
  const auto& only = options_.only_interfaces;
  for (const auto& i : config.interfaces())
    if (only.empty() || std::find(only.begin(), only.end(), i) != only.end()) interfaces_.push_back(i);
  if (interfaces_.empty())
    throw std::invalid_argument("no configured cylinder sits on the interfaces given by --interface");
  for (const auto& spec : config.cylinders) {
    const auto it = std::find(interfaces_.begin(), interfaces_.end(), spec.interface);
    if (it == interfaces_.end()) continue;
    CylinderNodeConfig nc;
    nc.name = spec.name;
    nc.node_id = static_cast<uint8_t>(spec.node_id);
    nc.dynamics = spec.dynamics;
    if (options_.time_constant_s) nc.dynamics.time_constant_s = *options_.time_constant_s;
    if (options_.rate_limit_N_per_s) nc.dynamics.rate_limit_N_per_s = *options_.rate_limit_N_per_s;
    nc.control_period_s =
        options_.control_period_s.value_or(config.control_period_s.value_or(CanConfig::kDefaultControlPeriod_s));
    nc.heartbeat_period_s = config.heartbeat_period_s;
    nc.rpdo_timeout_syncs = options_.rpdo_timeout_syncs;
    SimNode n;
    n.node = std::make_unique<CylinderNode>(nc);
    n.node->set_stroke_m(options_.stroke_m);
    n.interface_index = static_cast<std::size_t>(it - interfaces_.begin());
    names_.push_back(spec.name);
    nodes_.push_back(std::move(n));
  }
}

void CylinderSimLoop::health(CylinderSimIo& io, HealthSeverity severity, uint32_t code, const std::string& text) {
  io.publish_health({severity, code, text});
  ++summary_.health_events;
}

void CylinderSimLoop::apply_fault(CylinderSimIo& io, const FaultRequest& cmd) {
  using Verdict = CylinderFaultRequest::Verdict;
  const auto r = resolve_cylinder_fault(cmd.target, cmd.kind, names_);
  if (r.verdict == Verdict::kNotOurs) return;  // a fault for another process
  if (r.verdict == Verdict::kRejected) {
    ++summary_.fault_commands_rejected;
    health(io, HealthSeverity::kWarning, health::kFaultCommandRejected, r.rejection);
    return;
  }
  for (const std::size_t i : r.cylinders) {
    SimNode& n = nodes_[i];
    if (r.clear) {
      for (const auto& [name, k] : cylinder_fault_kinds()) batch_->add(n.interface_index, n.node->set_fault(k, false));
      n.clear_at_s.clear();
      ++summary_.faults_cleared;
    } else {
      batch_->add(n.interface_index, n.node->set_fault(r.fault, true));
      if (cmd.duration_s > 0.0) n.clear_at_s[r.fault] = io.now_s() + cmd.duration_s;
      ++summary_.faults_injected;
    }
    health(io, r.clear ? HealthSeverity::kInfo : HealthSeverity::kWarning,
           r.clear ? health::kFaultCleared : health::kFaultInjected,
           n.node->config().name + ": fault " + cmd.kind +
               (cmd.duration_s > 0.0 ? " for " + std::to_string(cmd.duration_s) + " s" : ""));
  }
}

CylinderSimSummary CylinderSimLoop::run(CanBus& bus, CylinderSimIo& io) {
  if (bus.size() != interfaces_.size())
    throw std::invalid_argument("CylinderSimLoop::run: the bus must be opened on interfaces()");
  summary_ = CylinderSimSummary{};
  summary_.cylinders = nodes_.size();
  summary_.interfaces = interfaces_.size();
  batch_.emplace(bus.size());
  double last_tx_report_s = -1e9;
  auto send_batch = [&](double now_s) {
    batch_->flush([&](std::size_t i, const std::vector<CanFrame>& frames) {
      TransportError err;
      const std::size_t sent = bus.send_batch(i, frames, &err);
      summary_.frames_sent += sent;
      summary_.frames_dropped += frames.size() - std::min(sent, frames.size());
      if (sent < frames.size() && now_s - last_tx_report_s >= 1.0) {  // at most one warning per second
        last_tx_report_s = now_s;
        const auto& t = bus.tx_stats(i);
        spdlog::warn("{} (totals: {} ENOBUFS, {} EAGAIN, {} other dropped, {} sent)", err.text, t.dropped_enobufs,
                     t.dropped_eagain, t.dropped_other, t.sent);
      }
      return sent;
    });
  };

  const double now0 = io.now_s();
  for (auto& n : nodes_) batch_->add(n.interface_index, n.node->power_on(now0));
  send_batch(now0);
  io.report_started("cylinder_sim started: " + std::to_string(nodes_.size()) + " cylinders on " +
                    std::to_string(bus.size()) + " interface(s)");
  ++summary_.health_events;

  const double t_end = options_.duration_s > 0.0 ? io.now_s() + options_.duration_s : 0.0;
  std::vector<TransportError> errors;
  double now = io.now_s();
  // The wall clock of the loop's stalls (LoopTiming's events), without another clock read per iteration.
  struct timespec rt{};
  ::clock_gettime(CLOCK_REALTIME, &rt);
  const int64_t realtime_minus_now_ns =
      static_cast<int64_t>(rt.tv_sec) * 1'000'000'000LL + rt.tv_nsec - static_cast<int64_t>(1e9 * now);
  auto wall_ns = [&](double t) { return static_cast<int64_t>(1e9 * t) + realtime_minus_now_ns; };
  while (!io.stop_requested()) {
    if (t_end > 0.0 && now >= t_end) break;
    errors.clear();
    const double wake_by = now + 1e-9 * static_cast<double>(kPollWaitNs);
    const auto received = bus.receive(kPollWaitNs, &errors);
    now = io.now_s();  // one clock read per iteration (a system call costs ~100 us in the user-mode guest)
    const double woke = now;
    summary_.timing.wake_late.note_ns(static_cast<int64_t>(1e9 * (now - wake_by)), wall_ns(now));
    summary_.frames_received += received.size();
    for (const auto& rf : received)
      for (auto& n : nodes_)
        if (n.interface_index == rf.interface_index) batch_->add(n.interface_index, n.node->receive(rf.frame));
    for (const auto& e : errors) spdlog::warn("{}", e.text);
    if (!errors.empty()) bus.maintain();
    for (auto& n : nodes_) {
      batch_->add(n.interface_index, n.node->poll(now));
      for (auto it = n.clear_at_s.begin(); it != n.clear_at_s.end();) {
        if (now >= it->second) {
          batch_->add(n.interface_index, n.node->set_fault(it->first, false));
          ++summary_.faults_cleared;
          health(io, HealthSeverity::kInfo, health::kFaultCleared, n.node->config().name + ": fault duration over, cleared");
          it = n.clear_at_s.erase(it);
        } else {
          ++it;
        }
      }
    }
    while (auto f = io.next_fault()) apply_fault(io, *f);
    send_batch(now);
    if (!received.empty()) {  // the work of a SYNC's answer (one more clock read, only then)
      now = io.now_s();
      summary_.timing.work.note_ns(static_cast<int64_t>(1e9 * (now - woke)), wall_ns(now));
    }
  }
  spdlog::info("cylinder_sim: stopped");
  batch_.reset();
  return summary_;
}

}  // namespace hil::can
