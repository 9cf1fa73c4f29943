#include "actuator_gw/gateway.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace hil::can {
namespace {

constexpr double kNsPerS = 1e9;
// A measured force may overshoot the limit a little on a real cylinder; beyond this factor it is rejected.
constexpr double kMeasuredForceTolerance = 1.1;

int64_t to_ns(double s) { return static_cast<int64_t>(std::llround(s * kNsPerS)); }

std::string fmt_percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

bool is_fault(uint8_t state) {
  return state == static_cast<uint8_t>(DeviceState::kFaultHold) ||
         state == static_cast<uint8_t>(DeviceState::kFaultDisabled);
}

}  // namespace

Gateway::Gateway(CanConfig config, GatewayOptions options) : config_(std::move(config)), options_(options) {
  if (const std::string e = config_.validate(); !e.empty()) throw std::invalid_argument(e);
  if (!(options_.control_period_s > 0.0)) throw std::invalid_argument("gateway: control_period_s must be > 0");
  interfaces_ = config_.interfaces();
  for (const auto& name : interfaces_) {
    Iface i;
    i.name = name;
    ifaces_.push_back(i);
  }
  for (const auto& spec : config_.cylinders) {
    Cylinder c;
    c.spec = spec;
    c.interface_index =
        static_cast<std::size_t>(std::find(interfaces_.begin(), interfaces_.end(), spec.interface) - interfaces_.begin());
    c.force_limit_N = static_cast<int32_t>(std::floor(spec.dynamics.force_max_N));
    cylinders_.push_back(c);
  }
}

void Gateway::report(HealthSeverity severity, uint32_t code, const std::string& subject, const std::string& text,
                     int64_t now_ns, const std::vector<std::string>& actuators) {
  // An event that names cylinders is a transition of theirs (lost, restored, faulty): its consumers track them
  // (the mpc takes a cylinder out of its problem and back on them), so it is never suppressed as a repeat. It
  // comes at most once per transition, aggregated per tick.
  if (!actuators.empty()) {
    health_.push_back({severity, code, text, actuators});
    return;
  }
  std::string t = text;
  for (auto& r : repeats_) {
    if (r.code != code || r.subject != subject) continue;
    if (now_ns - r.last_ns < to_ns(options_.health_repeat_s)) {
      ++r.suppressed;
      return;
    }
    if (r.suppressed > 0) t += " (" + std::to_string(r.suppressed) + " similar events suppressed)";
    r.last_ns = now_ns;
    r.suppressed = 0;
    health_.push_back({severity, code, t, actuators});
    return;
  }
  repeats_.push_back({code, subject, now_ns, 0});
  health_.push_back({severity, code, t, actuators});
}

std::optional<std::size_t> Gateway::cylinder_of(std::size_t iface, uint8_t node) const {
  for (std::size_t i = 0; i < cylinders_.size(); ++i)
    if (cylinders_[i].interface_index == iface && cylinders_[i].spec.node_id == node) return i;
  return std::nullopt;
}

std::vector<OutgoingFrame> Gateway::nmt_start(std::size_t iface) {
  std::vector<OutgoingFrame> out;
  for (const auto& c : cylinders_) {
    if (c.interface_index != iface) continue;
    const CanFrame f = encode(NmtCommand{NmtCommandSpecifier::kStart, static_cast<uint8_t>(c.spec.node_id)});
    count_bits(iface, f);
    out.push_back({iface, f});
  }
  return out;
}

std::vector<OutgoingFrame> Gateway::start(int64_t now_ns) {
  started_ = true;
  start_ns_ = now_ns;
  for (auto& i : ifaces_) i.window_start_ns = now_ns;
  std::vector<OutgoingFrame> out;
  for (std::size_t i = 0; i < ifaces_.size(); ++i) {
    auto f = nmt_start(i);
    out.insert(out.end(), f.begin(), f.end());
  }
  return out;
}

std::string Gateway::started_text() const {
  return "actuator_gw started: " + std::to_string(cylinders_.size()) + " cylinders on " +
         std::to_string(ifaces_.size()) + " interface(s); NMT start sent";
}

std::vector<OutgoingFrame> Gateway::on_command(const CommandSample& sample, int64_t now_ns) {
  const std::string subject = "command";
  if (!sample.rejected.empty()) {
    report(HealthSeverity::kError, health::kCommandRejected, subject + "/length",
           "mpc/command seq " + std::to_string(sample.seq) + " rejected: " + sample.rejected, now_ns);
    return {};
  }
  if (sample.force_N.size() != cylinders_.size()) {
    report(HealthSeverity::kError, health::kCommandRejected, subject + "/length",
           "mpc/command seq " + std::to_string(sample.seq) + " rejected: " + std::to_string(sample.force_N.size()) +
               " forces for " + std::to_string(cylinders_.size()) + " cylinders",
           now_ns);
    return {};
  }
  for (std::size_t i = 0; i < sample.force_N.size(); ++i) {
    if (!std::isfinite(sample.force_N[i])) {
      report(HealthSeverity::kError, health::kCommandRejected, subject + "/finite",
             "mpc/command seq " + std::to_string(sample.seq) + " rejected: force of " + cylinders_[i].spec.name +
                 " is not finite",
             now_ns);
      return {};
    }
  }
  const std::size_t n = cylinders_.size();
  if (!sample.plan_force_N.empty() &&
      (sample.plan_force_N.size() % n != 0 || sample.plan_force_N.size() / n > hil::dds::kMaxPlanRows ||
       sample.plan_step_ns == 0)) {
    report(HealthSeverity::kError, health::kCommandRejected, subject + "/plan",
           "mpc/command seq " + std::to_string(sample.seq) + " rejected: a plan of " +
               std::to_string(sample.plan_force_N.size()) + " forces for " + std::to_string(n) +
               " cylinders with plan_step_ns " + std::to_string(sample.plan_step_ns) + " (whole rows, at most " +
               std::to_string(hil::dds::kMaxPlanRows) + ", a step > 0)",
           now_ns);
    return {};
  }
  for (std::size_t k = 0; k < sample.plan_force_N.size(); ++k) {
    if (!std::isfinite(sample.plan_force_N[k])) {
      report(HealthSeverity::kError, health::kCommandRejected, subject + "/finite",
             "mpc/command seq " + std::to_string(sample.seq) + " rejected: planned force " + std::to_string(k / n) +
                 " of " + cylinders_[k % n].spec.name + " is not finite",
             now_ns);
      return {};
    }
  }
  if (sample.valid_until_ns < sample.stamp_ns) {
    report(HealthSeverity::kError, health::kCommandRejected, subject + "/valid_until",
           "mpc/command seq " + std::to_string(sample.seq) + " rejected: valid_until_ns " +
               std::to_string(sample.valid_until_ns) + " before stamp_ns " + std::to_string(sample.stamp_ns),
           now_ns);
    return {};
  }
  command_ = sample;
  std::string clamped;
  auto clamp_row = [&](double* row, const std::string& what) {
    for (std::size_t i = 0; i < n; ++i) {
      const double limit = cylinders_[i].force_limit_N;
      double& f = row[i];
      if (f > limit || f < -limit) {
        if (!clamped.empty()) clamped += ", ";
        clamped += what + cylinders_[i].spec.name + " " + std::to_string(f) + " N";
        f = std::clamp(f, -limit, limit);
      }
    }
  };
  clamp_row(command_.force_N.data(), "");
  for (std::size_t r = 0; r < plan_rows(); ++r)
    clamp_row(command_.plan_force_N.data() + r * n, "planned " + std::to_string(r) + " ");
  if (!clamped.empty())
    report(HealthSeverity::kWarning, health::kCommandClamped, subject,
           "mpc/command seq " + std::to_string(sample.seq) + ": clamped to force_max_N: " + clamped, now_ns);
  have_command_ = true;
  command_received_ns_ = now_ns;
  ++command_counter_;
  for (auto& i : ifaces_) {
    const bool made_after_recovery = sample.stamp_ns > i.recovered_stamp_ns && sample.stamp_ns >= i.recovered_sim_ns;
    if (i.up && i.fresh_command_required && now_ns >= i.recovered_ns && made_after_recovery)
      i.fresh_command_required = false;
  }
  if (options_.sync_on_command) {
    evaluate_command(now_ns);
    return period_frames(now_ns);
  }
  return {};
}

bool Gateway::evaluate_command(int64_t now_ns) {
  bool valid = false;
  if (have_command_) {
    const int64_t elapsed_ns = std::max<int64_t>(0, now_ns - command_received_ns_);
    if (options_.sync_on_command) {
      valid = elapsed_ns <= to_ns(options_.lockstep_timeout_s);
    } else {
      // The simulation time now, as the gateway knows it: the command's stamp plus the wall time since it came.
      const uint64_t sim_now = command_.stamp_ns + static_cast<uint64_t>(elapsed_ns);
      const auto input = hil::dds::command_input_at(command_.stamp_ns, command_.valid_until_ns, command_.plan_step_ns,
                                                    plan_rows(), sim_now);
      valid = input.has_value();
      command_input_ = input.value_or(0);
    }
  }
  if (!valid && (command_valid_ || !stale_reported_)) {
    const std::size_t rows = plan_rows();
    const std::string why =
        have_command_ ? "mpc/command seq " + std::to_string(command_.seq) + " went stale (past valid_until_ns " +
                            std::to_string(command_.valid_until_ns) +
                            (rows > 0 ? " + " + std::to_string(rows) + " planned periods" : std::string()) + ")"
                      : "no mpc/command received yet";
    // Before the first command: one control period of grace, in lockstep the lockstep timeout (the plant's
    // clock has not started before the first command, so nothing is late yet).
    const int64_t grace_ns =
        to_ns(options_.sync_on_command ? options_.lockstep_timeout_s : options_.control_period_s);
    if (started_ && (have_command_ || now_ns - start_ns_ > grace_ns)) {
      report(HealthSeverity::kError, health::kCommandStale, "stale", why + "; every cylinder to HOLD", now_ns);
      stale_reported_ = true;
    }
  }
  if (valid && !command_valid_) {
    report(HealthSeverity::kInfo, health::kCommandResumed, "resumed",
           "mpc/command seq " + std::to_string(command_.seq) + " valid; cylinders enabled", now_ns);
    stale_reported_ = false;
  }
  command_valid_ = valid;
  return valid;
}

bool Gateway::feedback_complete() const {
  return std::all_of(cylinders_.begin(), cylinders_.end(), [this](const Cylinder& c) {
    return c.answered || (options_.sync_on_command && (c.tpdo_missing_reported || c.heartbeat_lost ||
                                                       !ifaces_[c.interface_index].up));
  });
}

void Gateway::publish_pending_state() {
  if (!state_pending_) return;
  for (std::size_t i = 0; i < cylinders_.size(); ++i) {
    const Cylinder& c = cylinders_[i];
    pending_.force_N[i] = c.force_N;
    pending_.stroke_m[i] = c.stroke_m;
    uint8_t s = c.device_state;
    if (!c.answered) s |= kStatusNoFeedback;
    if (c.heartbeat_lost) s |= kStatusNodeLost;
    pending_.status[i] = s;
  }
  pending_.complete = std::all_of(cylinders_.begin(), cylinders_.end(), [](const Cylinder& c) { return c.answered; });
  ready_ = pending_;
  state_pending_ = false;
}

std::vector<OutgoingFrame> Gateway::period_frames(int64_t now_ns) {
  publish_pending_state();
  std::vector<OutgoingFrame> out;
  const bool valid = command_valid_;
  bool any_active = false;
  CylinderList missing;
  for (auto& c : cylinders_) {
    Iface& iface = ifaces_[c.interface_index];
    // TPDO supervision of the previous SYNC.
    if (sync_index_ > 0 && iface.up && !c.answered) {
      ++c.periods_without_tpdo;
      if (c.periods_without_tpdo >= options_.tpdo_missing_periods && !c.tpdo_missing_reported) {
        c.tpdo_missing_reported = true;
        missing.add(c.spec.name, "node " + std::to_string(c.spec.node_id) + " on " + iface.name);
      }
    }
    c.answered = false;
    if (!iface.up) continue;
    const bool hold = !valid || iface.fresh_command_required;
    Rpdo p;
    p.node_id = static_cast<uint8_t>(c.spec.node_id);
    p.control.enable = true;
    p.control.hold = hold;
    p.control.counter = command_counter_;
    if (!hold) {
      carried_ = {command_.stamp_ns, command_.seq};
      const std::size_t index = static_cast<std::size_t>(&c - cylinders_.data());
      const double f = command_input_ == 0 ? command_.force_N[index]
                                           : command_.plan_force_N[(command_input_ - 1) * cylinders_.size() + index];
      // force_to_wire saturates at the wire range; the clamp above already keeps it within force_max_N.
      p.force_setpoint_N = std::clamp(force_to_wire(f), -c.force_limit_N, c.force_limit_N);
      any_active = true;
    }
    c.holding = hold;
    const CanFrame f = encode(p);
    count_bits(c.interface_index, f);
    out.push_back({c.interface_index, f});
  }
  if (any_active && command_input_ > 0) ++planned_input_periods_;
  if (!missing.empty())
    report(HealthSeverity::kError, health::kTpdoMissing, "tpdo-missing",
           "no TPDO1 for " + std::to_string(options_.tpdo_missing_periods) + " SYNC periods from " + missing.text, now_ns,
           missing.names);
  for (std::size_t i = 0; i < ifaces_.size(); ++i) {
    Iface& iface = ifaces_[i];
    if (!iface.up) continue;
    iface.sync_counter = static_cast<uint8_t>(iface.sync_counter % kMaxSyncCounter + 1);
    const CanFrame f = encode(Sync{iface.sync_counter});
    count_bits(i, f);
    out.push_back({i, f});
  }
  ++sync_index_;
  last_sync_ns_ = now_ns;
  state_pending_ = true;
  pending_ = StateSample{};
  pending_.sync_index = sync_index_;
  if (have_command_) {
    const int64_t elapsed_ns = std::max<int64_t>(0, now_ns - command_received_ns_);
    pending_.stamp_ns = options_.sync_on_command ? command_.stamp_ns
                                                  : command_.stamp_ns + static_cast<uint64_t>(elapsed_ns);
    pending_.seq = command_.seq;
  }
  pending_.force_N.assign(cylinders_.size(), 0.0);
  pending_.stroke_m.assign(cylinders_.size(), 0.0);
  pending_.status.assign(cylinders_.size(), 0);
  return out;
}

std::vector<OutgoingFrame> Gateway::tick(int64_t now_ns) {
  // Heartbeat consumer; events of one tick are aggregated (one event, not one per cylinder).
  CylinderList lost;
  for (auto& c : cylinders_) {
    const int64_t ref = std::max(c.last_heartbeat_ns, start_ns_);
    if (started_ && !c.heartbeat_lost && now_ns - ref > to_ns(options_.heartbeat_timeout_s)) {
      c.heartbeat_lost = true;
      lost.add(c.spec.name, "node " + std::to_string(c.spec.node_id) + " on " + c.spec.interface);
    }
  }
  if (!lost.empty())
    report(HealthSeverity::kError, health::kHeartbeatLost, "heartbeat-lost",
           "no heartbeat for " + std::to_string(options_.heartbeat_timeout_s) + " s from " + lost.text, now_ns,
           lost.names);
  if (!restored_heartbeat_.empty())
    report(HealthSeverity::kInfo, health::kHeartbeatRestored, "heartbeat-restored",
           "heartbeat restored: " + restored_heartbeat_.text, now_ns, restored_heartbeat_.names);
  if (!restored_tpdo_.empty())
    report(HealthSeverity::kInfo, health::kTpdoMissing, "tpdo-restored",
           "TPDO1 received again from " + restored_tpdo_.text, now_ns, restored_tpdo_.names);
  if (!booted_.empty())
    report(HealthSeverity::kWarning, health::kNodeBoot, "boot",
           "booted (NMT start sent; HOLD until a valid command): " + booted_.text, now_ns, booted_.names);
  restored_heartbeat_.clear();
  restored_tpdo_.clear();
  booted_.clear();
  // Bus load per interface over the window.
  for (auto& i : ifaces_) {
    const int64_t span = now_ns - i.window_start_ns;
    if (span >= to_ns(options_.bus_load_window_s)) {
      const double seconds = static_cast<double>(span) / kNsPerS;
      i.load_percent = 100.0 * static_cast<double>(i.window_bits) / (config_.bitrate_bps * seconds);
      if (i.last_report_ns == 0 || now_ns - i.last_report_ns >= to_ns(options_.bus_load_report_s) - span / 2) {
        i.last_report_ns = now_ns;
        health_.push_back({HealthSeverity::kInfo, health::kBusLoad,
                         "bus_load " + i.name + " " + fmt_percent(i.load_percent) + " % (" +
                             std::to_string(i.window_bits) + " bits in " + fmt_percent(seconds) + " s at " +
                             std::to_string(static_cast<long long>(config_.bitrate_bps)) + " bit/s)"});
      }
      i.window_bits = 0;
      i.window_start_ns = now_ns;
    }
  }
  const bool was_valid = command_valid_;
  const bool valid = evaluate_command(now_ns);
  if (!options_.sync_on_command) return period_frames(now_ns);
  // Lockstep: do not wait for cylinders that cannot answer (see GatewayOptions::feedback_timeout_s).
  if (state_pending_ && (feedback_complete() || (options_.feedback_timeout_s > 0 &&
                                                 now_ns - last_sync_ns_ >= to_ns(options_.feedback_timeout_s))))
    publish_pending_state();
  // Lockstep: SYNCs come with commands; when they stop, HOLD goes out once (it acts on reception).
  std::vector<OutgoingFrame> out;
  if (was_valid && !valid) {
    for (auto& c : cylinders_) {
      if (!ifaces_[c.interface_index].up) continue;
      Rpdo p;
      p.node_id = static_cast<uint8_t>(c.spec.node_id);
      p.control.enable = true;
      p.control.hold = true;
      p.control.counter = command_counter_;
      c.holding = true;
      const CanFrame f = encode(p);
      count_bits(c.interface_index, f);
      out.push_back({c.interface_index, f});
    }
  }
  return out;
}

std::vector<OutgoingFrame> Gateway::on_frame(const ReceivedFrame& rf, int64_t now_ns) {
  const std::size_t iface = rf.interface_index;
  if (iface >= ifaces_.size()) return {};
  const std::string& name = ifaces_[iface].name;
  count_bits(iface, rf.frame);
  if (rf.frame.error) {
    const BusErrorReport r = classify_error_frame(rf.frame);
    // Rate-limited per interface AND error class: a controller problem right after a bus-off is news, not a
    // repeat (a scenario's second fault was merged into the first one's suppressed count).
    report(r.bus_off ? HealthSeverity::kError : HealthSeverity::kWarning, health::kBusError,
           name + "/buserror/" + r.text, name + ": " + r.text, now_ns);
    return {};
  }
  const DecodeResult d = decode(rf.frame);
  if (!d.ok()) {
    ++rejected_frames_;
    report(HealthSeverity::kWarning, health::kMalformedFrame, name + "/malformed",
           name + ": ignored malformed frame: " + d.reason, now_ns);
    return {};
  }
  const Message& m = *d.message;
  auto foreign = [&](const std::string& why) {
    ++rejected_frames_;
    report(HealthSeverity::kWarning, health::kForeignFrame, name + "/foreign",
           name + ": ignored foreign frame (" + why + "): " + describe(m) + " [" + describe(rf.frame) + "]", now_ns);
    return std::vector<OutgoingFrame>{};
  };
  if (std::holds_alternative<Rpdo>(m) || std::holds_alternative<Sync>(m) || std::holds_alternative<NmtCommand>(m))
    return foreign("another master on the bus? only actuator_gw sends RPDO, SYNC and NMT");

  if (const auto* t = std::get_if<Tpdo>(&m)) {
    const auto ci = cylinder_of(iface, t->node_id);
    if (!ci) return foreign("node " + std::to_string(t->node_id) + " is not configured on " + name);
    Cylinder& c = cylinders_[*ci];
    if (std::abs(static_cast<double>(t->force_N)) > kMeasuredForceTolerance * c.force_limit_N) {
      ++rejected_frames_;
      report(HealthSeverity::kWarning, health::kMalformedFrame, name + "/malformed",
             name + ": ignored TPDO1 of " + c.spec.name + ": measured force " + std::to_string(t->force_N) +
                 " N beyond the cylinder's limit " + std::to_string(c.force_limit_N) + " N",
             now_ns);
      return {};
    }
    const uint8_t state = static_cast<uint8_t>(t->status.state);
    if (is_fault(state) && !c.in_fault) {
      c.in_fault = true;
      health_.push_back({HealthSeverity::kError, health::kNodeFault,
                         c.spec.name + " (node " + std::to_string(c.spec.node_id) + " on " + name + ") in " +
                             std::string(to_string(t->status.state)) + (t->status.pressure_low ? ": pressure low" : "") +
                             (t->status.stuck ? ": stuck" : "")});
    } else if (!is_fault(state) && c.in_fault) {
      c.in_fault = false;
      health_.push_back({HealthSeverity::kInfo, health::kNodeFault,
                         c.spec.name + " left its fault state: " + std::string(to_string(t->status.state))});
    }
    c.device_state = state;
    c.force_N = force_from_wire(t->force_N);
    c.stroke_m = stroke_from_wire(t->stroke_um);
    c.answered = true;
    c.periods_without_tpdo = 0;
    if (c.tpdo_missing_reported) {
      c.tpdo_missing_reported = false;
      restored_tpdo_.add(c.spec.name);
    }
    if (state_pending_ && feedback_complete()) publish_pending_state();
    return {};
  }
  if (const auto* h = std::get_if<Heartbeat>(&m)) {
    const auto ci = cylinder_of(iface, h->node_id);
    if (!ci) return foreign("node " + std::to_string(h->node_id) + " is not configured on " + name);
    Cylinder& c = cylinders_[*ci];
    c.last_heartbeat_ns = now_ns;
    if (c.heartbeat_lost) {
      c.heartbeat_lost = false;
      restored_heartbeat_.add(c.spec.name);
    }
    if (h->state == NmtState::kBootUp)
      booted_.add(c.spec.name, "node " + std::to_string(c.spec.node_id) + " on " + name);
    if (started_ && h->state != NmtState::kOperational) {
      const CanFrame f = encode(NmtCommand{NmtCommandSpecifier::kStart, h->node_id});
      count_bits(iface, f);
      return {{iface, f}};
    }
    return {};
  }
  if (const auto* e = std::get_if<Emergency>(&m)) {
    const auto ci = cylinder_of(iface, e->node_id);
    if (!ci) return foreign("node " + std::to_string(e->node_id) + " is not configured on " + name);
    const HealthSeverity sev = e->error_code == emcy::kNoError ? HealthSeverity::kInfo
                               : (e->error_code == emcy::kSetpointOutOfRange || e->error_code == emcy::kPdoLength)
                                   ? HealthSeverity::kWarning
                                   : HealthSeverity::kError;
    report(sev, health::kEmergency, cylinders_[*ci].spec.name + "/emcy/" + std::to_string(e->error_code),
           cylinders_[*ci].spec.name + ": " + describe(m), now_ns, {cylinders_[*ci].spec.name});
    return {};
  }
  return {};
}

std::vector<OutgoingFrame> Gateway::on_link(std::size_t index, bool up, int64_t now_ns) {
  Iface& iface = ifaces_.at(index);
  if (iface.up == up) return {};
  iface.up = up;
  if (!up) {
    iface.fresh_command_required = true;
    health_.push_back({HealthSeverity::kError, health::kLinkDown,
                       iface.name + " is down: its cylinders get no commands (node-side watchdog holds them)"});
    return {};
  }
  iface.fresh_command_required = true;
  iface.recovered_ns = now_ns;
  // A command is fresh only if it was made after the recovery: its stamp must be newer than the newest
  // command known now and not older than the simulation time now (so samples that were still queued in DDS
  // when the bus came back cannot re-enable the cylinders).
  iface.recovered_sim_ns = 0;
  iface.recovered_stamp_ns = 0;
  if (have_command_) {
    iface.recovered_stamp_ns = command_.stamp_ns;
    iface.recovered_sim_ns = command_.stamp_ns + static_cast<uint64_t>(std::max<int64_t>(0, now_ns - command_received_ns_));
  }
  health_.push_back({HealthSeverity::kWarning, health::kLinkUp,
                     iface.name + " is up again: NMT start sent; HOLD until a command received after recovery"});
  return nmt_start(index);
}

void Gateway::on_transport_error(const TransportError& error, int64_t now_ns) {
  const std::string name = error.interface_index < ifaces_.size() ? ifaces_[error.interface_index].name : "?";
  report(HealthSeverity::kError, health::kTransportError, name + "/transport/" + std::to_string(error.errno_value),
         error.text, now_ns);
}

void Gateway::on_tx_dropped(const TransportError& error, std::size_t dropped, const TxStats& totals,
                            int64_t now_ns) {
  if (dropped == 0) return;
  const std::string name = error.interface_index < ifaces_.size() ? ifaces_[error.interface_index].name : "?";
  report(HealthSeverity::kWarning, health::kTxDropped, name + "/tx",
         name + ": " + std::to_string(dropped) + " frames dropped at send (" + error.text + "); totals: " +
             std::to_string(totals.dropped_enobufs) + " ENOBUFS (tx queue full), " +
             std::to_string(totals.dropped_eagain) + " EAGAIN (socket buffer full), " +
             std::to_string(totals.dropped_other) + " other, " + std::to_string(totals.sent) + " sent",
         now_ns);
}

void Gateway::on_missed_periods(uint64_t missed, uint64_t missed_total, int64_t late_ns, int64_t now_ns) {
  if (missed == 0) return;
  report(HealthSeverity::kWarning, health::kPeriodsMissed, "periods",
         "periodic loop " + std::to_string(late_ns / 1000) + " us late: " + std::to_string(missed) +
             " control period(s) skipped (" + std::to_string(missed_total) + " in total); no SYNC for them",
         now_ns);
}

std::optional<StateSample> Gateway::take_state() {
  std::optional<StateSample> s;
  s.swap(ready_);
  return s;
}

std::vector<HealthReport> Gateway::take_health() {
  std::vector<HealthReport> h;
  h.swap(health_);
  return h;
}

}  // namespace hil::can
