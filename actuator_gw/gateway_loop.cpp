#include "actuator_gw/gateway_loop.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <utility>

#include <spdlog/spdlog.h>

#include "actuator_gw/frame_batch.hpp"
#include "actuator_gw/ideal_cylinders.hpp"
#include "actuator_gw/tick_schedule.hpp"
#include "idl/json.hpp"
#include "idl/registry.hpp"

namespace hil::can {

int min_txqueuelen(const CanConfig& config, const std::vector<std::string>& interfaces) {
  int most = 0;
  for (const auto& name : interfaces) {
    int n = 0;
    for (const auto& c : config.cylinders) n += c.interface == name ? 1 : 0;
    most = std::max(most, n + 1);
  }
  return std::max(64, 2 * most);
}

std::string GatewaySummary::to_json() const {
  if (cylinders == GatewayLoopConfig::Cylinders::kCan) return hil::can::to_json(counters);
  hil::Json j;
  j["cylinders"] = "ideal";
  j["commands"] = counters.commands;
  j["commands_rejected"] = commands_rejected;
  j["states"] = counters.states;
  j["health_events"] = counters.health_events;
  return hil::json::dump(j);
}

GatewayLoop::GatewayLoop(CanConfig config, GatewayOptions options, GatewayLoopConfig loop_config)
    : config_(std::move(config)), options_(options), loop_config_(std::move(loop_config)) {}

void GatewayLoop::health(GatewayIo& io, const HealthReport& report) {
  io.publish_health(report);
  ++summary_.counters.health_events;
}

void GatewayLoop::report_rejections(GatewayIo& io) {
  if (auto text = io.participant_rejected())
    health(io, {HealthSeverity::kError, hil::codes::dds::kHealthParticipantRejected, *text});
}

void GatewayLoop::take_command_stamp(const CommandSample& command) {
  ++summary_.counters.commands;
  if (!summary_.newest_command_stamp_ns || command.stamp_ns > *summary_.newest_command_stamp_ns)
    summary_.newest_command_stamp_ns = command.stamp_ns;
}

void GatewayLoop::publish(GatewayIo& io, const StateSample& state) {
  io.publish_state(state);
  ++summary_.counters.states;
}

GatewaySummary GatewayLoop::run(GatewayIo& io) {
  summary_ = GatewaySummary{};
  summary_.cylinders = loop_config_.cylinders;
  if (lockstep()) {
    spdlog::info("lockstep: waiting for an mpc/command writer before offering actuators/state");
    while (!io.await_command_writer(kWriterPoll)) {
      if (io.stop_requested()) {
        summary_.end = GatewaySummary::End::kNotStarted;
        return summary_;
      }
    }
  }
  io.open_outputs();
  const int64_t t0 = io.now_ns();
  const int64_t t_end =
      loop_config_.duration_s > 0.0 ? t0 + static_cast<int64_t>(loop_config_.duration_s * 1e9) : 0;
  if (loop_config_.cylinders == GatewayLoopConfig::Cylinders::kIdeal)
    run_ideal(io, t_end);
  else
    run_can(io, t_end);
  summary_.end = io.stop_requested() ? GatewaySummary::End::kStopped : GatewaySummary::End::kDuration;
  return summary_;
}

void GatewayLoop::run_ideal(GatewayIo& io, int64_t t_end) {
  IdealCylinders ideal(config_);
  io.report_started("actuator_gw started with ideal cylinders (" + std::to_string(ideal.size()) + ")");
  ++summary_.counters.health_events;
  std::string why;
  while (!io.stop_requested() && (t_end == 0 || io.now_ns() < t_end)) {
    report_rejections(io);
    CommandSample cmd;
    if (!io.take_command(cmd, kIdealWait)) continue;
    take_command_stamp(cmd);
    if (auto s = ideal.apply(cmd, &why)) {
      publish(io, *s);
    } else {
      ++summary_.commands_rejected;
      health(io, {HealthSeverity::kError, health::kCommandRejected, why});
    }
  }
}

void GatewayLoop::run_can(GatewayIo& io, int64_t t_end) {
  auto& c = summary_.counters;
  Gateway gw(config_, options_);
  const int64_t period_ns = static_cast<int64_t>(std::llround(options_.control_period_s * 1e9));
  CanBus& bus = io.open_bus(gw.interfaces(), min_txqueuelen(config_, gw.interfaces()));
  const bool rpdo_log = !loop_config_.rpdo_log_path.empty();
  if (rpdo_log) summary_.rpdo_sent.reserve(1 << 16);
  std::optional<Gateway::Carried> last_carried;
  auto warnings = [&] {
    for (const auto& w : bus.take_warnings()) health(io, {HealthSeverity::kWarning, health::kTxQueueShort, w.text});
  };
  warnings();
  FrameBatch batch(bus.size());
  auto send_batch = [&](int64_t now) {
    batch.flush([&](std::size_t i, const std::vector<CanFrame>& frames) {
      TransportError err;
      const std::size_t sent = bus.send_batch(i, frames, &err);
      c.frames_sent += sent;
      if (sent < frames.size()) {
        c.frames_dropped += frames.size() - sent;
        // A full queue or socket buffer is counted and reported (818); any other failure as before (815).
        if (err.errno_value == ENOBUFS || err.errno_value == EAGAIN || err.errno_value == EWOULDBLOCK)
          gw.on_tx_dropped(err, frames.size() - sent, bus.tx_stats(i), now);
        else
          gw.on_transport_error(err, now);
      }
      return sent;
    });
  };
  auto flush = [&] {
    report_rejections(io);
    for (const auto& h : gw.take_health()) health(io, h);
    warnings();
    if (auto s = gw.take_state()) publish(io, *s);
  };
  int64_t now = io.now_ns();
  batch.add(gw.start(now));
  send_batch(now);
  io.report_started(gw.started_text());
  ++c.health_events;
  flush();
  now = io.now_ns();
  TickSchedule ticks(now + period_ns, period_ns);
  const int64_t realtime_minus_monotonic = io.realtime_ns() - io.now_ns();
  const int64_t grid_realtime_ns = ticks.deadline() + realtime_minus_monotonic;
  int64_t last_link_check = 0;
  int64_t late_sum_ns = 0;
  std::vector<bool> link_was_up(bus.size(), true);
  std::vector<TransportError> errors;
  std::optional<SyncPhaseLock> phase_lock;
  if (!lockstep() && loop_config_.sync_phase_lock) phase_lock.emplace(period_ns, loop_config_.phase_lock);
  std::optional<uint64_t> last_command_seq;
  while (!io.stop_requested()) {
    if (t_end > 0 && now >= t_end) break;
    errors.clear();
    const int64_t wait_ns = ticks.wait_ns(now, kMaxWaitNs);
    const int64_t wake_by_ns = now + wait_ns;
    const auto received = bus.receive(wait_ns, &errors);
    // One clock read per iteration (a system call costs ~100 us in the user-mode guest): the reactions to
    // the frames, the commands and the tick of this iteration all use it.
    now = io.now_ns();
    const int64_t woke_ns = now;
    c.timing.wake_late.note_ns(now - wake_by_ns, now + realtime_minus_monotonic);
    c.frames_received += received.size();
    for (const auto& rf : received) batch.add(gw.on_frame(rf, now));
    for (const auto& e : errors) gw.on_transport_error(e, now);
    CommandSample cmd;
    while (io.take_command(cmd, std::chrono::milliseconds(0))) {
      take_command_stamp(cmd);
      if (phase_lock && (!last_command_seq || cmd.seq != *last_command_seq)) phase_lock->on_command(now, ticks.deadline());
      last_command_seq = cmd.seq;
      if (rpdo_log) {
        // A row per command taken (sent_realtime_ns stays 0 if no batch ever carries it: superseded or
        // rejected), taken now on this host's realtime clock without another clock read (~100 us in the guest).
        summary_.rpdo_sent.push_back({cmd.stamp_ns, cmd.seq, 0, cmd.source_realtime_ns, cmd.reception_realtime_ns,
                                      now + realtime_minus_monotonic});
      }
      batch.add(gw.on_command(cmd, now));
    }
    const bool tick = ticks.due(now);
    if (tick) {
      if (now - last_link_check >= kLinkCheckNs) {
        last_link_check = now;
        bus.maintain();
        bool recovered = false;
        for (std::size_t i = 0; i < bus.size(); ++i) {
          const bool up = bus.link_up(i);
          recovered = recovered || (up && !link_was_up[i]);
          link_was_up[i] = up;
          batch.add(gw.on_link(i, up, now));
        }
        // In lockstep every command must be answered (the plant waits for its tick's state): the Gateway sends
        // HOLD and the SYNC for one made before the recovery (fresh_command_required), so none is dropped.
        if (recovered && !lockstep()) c.commands_dropped_at_recovery += io.drop_queued_commands();
      }
      batch.add(gw.tick(now));
      const uint64_t missed = ticks.advance(now);
      if (phase_lock) ticks.shift(phase_lock->correction());
      late_sum_ns += ticks.last_late_ns();
      if (missed > 0 && !lockstep()) gw.on_missed_periods(missed, ticks.missed(), ticks.last_late_ns(), now);
    }
    const bool sent_any = !batch.empty();
    send_batch(now);
    if (sent_any && rpdo_log) {
      const auto carried = gw.carried_command();
      if (carried && carried != last_carried) {
        // Its row is among the newest (a command is carried in the period it was taken in, or the next).
        auto& rows = summary_.rpdo_sent;
        const auto newest_end = rows.rbegin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(rows.size(), 16));
        auto row = std::find_if(rows.rbegin(), newest_end, [&](const RpdoSent& r) {
          return r.seq == carried->seq && r.stamp_ns == carried->stamp_ns;
        });
        if (row != newest_end && row->sent_realtime_ns == 0)
          row->sent_realtime_ns = io.realtime_ns();
        else
          rows.push_back({carried->stamp_ns, carried->seq, io.realtime_ns()});
        last_carried = carried;
      }
    }
    flush();
    // After sending and publishing, the clock has moved on: read it again so that the wait ends at the
    // deadline, not later (only when this iteration did work; an idle wake-up costs one read).
    if (sent_any || tick || !received.empty()) {
      now = io.now_ns();
      c.timing.work.note_ns(now - woke_ns, now + realtime_minus_monotonic);
    }
  }
  for (std::size_t i = 0; i < bus.size(); ++i)
    spdlog::info("bus_load {} {:.2f} %", bus.interface_name(i), gw.bus_load_percent(i));
  if (rpdo_log) {
    std::string error;
    if (write_rpdo_log(loop_config_.rpdo_log_path, summary_.rpdo_sent, &error))
      spdlog::info("--rpdo-log {}: {} commands", loop_config_.rpdo_log_path, summary_.rpdo_sent.size());
    else
      spdlog::error("--rpdo-log {}: cannot write: {}", loop_config_.rpdo_log_path, error);
  }
  c.frames_rejected = gw.rejected_frames();
  c.syncs = gw.sync_count();
  c.planned_input_periods = gw.planned_input_periods();
  c.bus_load_percent = gw.bus_load_percent(0);
  c.ticks = ticks.ticks();
  c.periods_missed = ticks.missed();
  c.tick_late_mean_us =
      ticks.ticks() > 0 ? 1e-3 * static_cast<double>(late_sum_ns) / static_cast<double>(ticks.ticks()) : 0.0;
  c.tick_late_max_us = 1e-3 * static_cast<double>(ticks.max_late_ns());
  c.period_ns = period_ns;
  c.tick_grid_realtime_ns = grid_realtime_ns;
  c.command_clock_delta_min_ns = io.command_clock_delta_min_ns();
  if (phase_lock) {
    c.sync_phase_moves = phase_lock->moves();
    c.sync_phase_moved_us = 1e-3 * static_cast<double>(phase_lock->moved_ns());
    c.sync_lead_median_us = 1e-3 * static_cast<double>(phase_lock->median_lead_ns());
  }
  for (std::size_t i = 0; i < bus.size(); ++i) {
    const auto& t = bus.tx_stats(i);
    c.tx.push_back({bus.interface_name(i), t.sent, t.dropped_enobufs, t.dropped_eagain, t.dropped_other,
                    bus.tx_queue(i).txqueuelen, bus.tx_queue(i).txqueuelen_at_open});
  }
}

}  // namespace hil::can
