// actuator_gw: mpc/command -> CAN RPDOs and SYNC; CAN TPDOs -> actuators/state; faults -> system/health.
//
//   actuator_gw --building deploy/buildings/paper-6storey.toml [--cylinders can|ideal] [--lockstep]
//   (--config is the same option under its old name; docs/actuator_gw.md)
//
// --cylinders can (default): the cylinders of the configuration on their CAN interfaces, through the
//   gateway logic of actuator_gw/gateway.hpp (NMT start-up, RPDO1 + SYNC every control period or, with
//   --lockstep, one SYNC per command sample; TPDO1 -> ActuatorState; heartbeat consumer; command
//   watchdog; link supervision; bus load per interface as HealthEvent code 800 once per second).
//   With --lockstep the actuators/state writer is created only once mpc/command has a writer (plant_sim's
//   lockstep start-up waits for that writer, so the plant's clock starts when a controller is there).
// --cylinders ideal: no CAN at all; every valid command is echoed as the state the cylinders reach
//   (actuator_gw/ideal_cylinders.hpp). The same topics, so swapping simulated, ideal and real cylinders is
//   configuration only.
// Publishes ActuatorState on actuators/state and HealthEvent (source "actuator_gw", host-clock stamps) on
// system/health, the cylinder events (HealthEvent::actuators) also on actuators/health, from a thread of their
// own (actuator_gw/async_publisher.hpp) into hil::dds::Process (idl/process_startup.hpp), which also gives the
// signals, --rt-priority, --dds-profiles and the participant. Logs go to stderr (SPDLOG_LEVEL honoured).
// Runs until SIGINT/SIGTERM (or --duration-s), then flushes and exits 0; with --json (CAN mode) the last line
// of stdout is one JSON object of counters. Exit codes (idl/registry.hpp): 0 done, 1 a runtime error (a CAN
// interface that cannot be opened, ...), 2 a bad command line or configuration file.
#include <time.h>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <memory>
#include <optional>

#include "actuator_gw/async_publisher.hpp"
#include "actuator_gw/can_config.hpp"
#include "actuator_gw/can_process.hpp"
#include "actuator_gw/frame_batch.hpp"
#include "actuator_gw/gateway.hpp"
#include "actuator_gw/gateway_report.hpp"
#include "actuator_gw/health_codes.hpp"
#include "actuator_gw/ideal_cylinders.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "actuator_gw/tick_schedule.hpp"
#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"

namespace {

int64_t monotonic_ns() {
  struct timespec ts;
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

constexpr int64_t kMaxWaitNs = 50'000'000;    // longest wait between ticks; commands wake the loop (eventfd)
constexpr int64_t kLinkCheckNs = 50'000'000;  // poll IFF_UP every 50 ms
constexpr std::chrono::seconds kWriterPoll{1};  // lockstep start-up: one wait for a command writer (a stop ends it)

// Health events go out from a thread of their own (actuator_gw/async_publisher.hpp), so that the CAN loop never
// waits for DDS: every event to system/health through the Process (which also logs it, on that thread), one that
// names cylinders (HealthEvent::actuators) also to actuators/health, the channel the mpc acts on.
using HealthPublisher = hil::can::AsyncPublisher<hil::msg::HealthEvent>;
HealthPublisher::Sink health_sink(hil::dds::Process& process, hil::dds::Writer<hil::msg::HealthEvent>& cylinders) {
  return [&process, &cylinders](const hil::msg::HealthEvent& e) {
    process.publish_health(e);
    if (!e.actuators().empty()) cylinders.write(e);
  };
}

struct Publisher {
  hil::dds::Writer<hil::msg::ActuatorState>& state;
  HealthPublisher& health;
  uint64_t health_count = 0;
  uint64_t state_count = 0;

  void event(const hil::can::HealthReport& r) {
    hil::msg::HealthEvent e = hil::dds::health_event(
        static_cast<uint64_t>(hil::can::SocketCanTransport::realtime_now_ns()), "actuator_gw",
        static_cast<hil::msg::Severity>(r.severity), r.code, r.text, r.actuators);
    if (!health.post(e)) hil::dds::log_health(e);  // logged when published; a dropped one (queue full) here
    ++health_count;
  }
  void publish(const hil::can::StateSample& s) {
    hil::msg::ActuatorState m;
    m.stamp_ns(s.stamp_ns);
    m.seq(s.seq);
    m.force_N(s.force_N);
    m.stroke_m(s.stroke_m);
    m.status(s.status);
    state.write(m);
    ++state_count;
  }
};

// The tx queue an interface needs: its largest burst of one iteration (one RPDO1 per cylinder and the SYNC,
// or NMT start for every node), twice over, and at least 64 frames.
int min_txqueuelen(const hil::can::CanConfig& config, const std::vector<std::string>& interfaces) {
  int most = 0;
  for (const auto& name : interfaces) {
    int n = 0;
    for (const auto& c : config.cylinders) n += c.interface == name ? 1 : 0;
    most = std::max(most, n + 1);
  }
  return std::max(64, 2 * most);
}

hil::can::CommandSample to_sample(const hil::msg::ActuatorCommand& c) {
  hil::can::CommandSample s;
  s.stamp_ns = c.stamp_ns();
  s.seq = c.seq();
  s.force_N = c.force_N();
  s.valid_until_ns = c.valid_until_ns();
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  hil::init_logging("actuator_gw");
  CLI::App app{"actuator_gw: SocketCAN gateway between mpc/command and the cylinders (see docs/actuator_gw.md)"};
  std::string config_path;
  std::string cylinders = "can";
  std::optional<double> period_s;
  double heartbeat_timeout_s = 0.0;
  double duration_s = 0.0;
  bool lockstep = false;
  bool json = false;
  hil::can::GatewayOptions options;
  hil::can::add_building_option(app, config_path);
  app.add_option("--cylinders", cylinders, "can: cylinders on CAN; ideal: no CAN, commands are the forces")
      ->check(CLI::IsMember({"can", "ideal"}));
  app.add_option("--period-s", period_s, "control period (default: the file's, else 0.01 s)");
  app.add_flag("--lockstep", lockstep, "one SYNC per command sample instead of a periodic SYNC");
  app.add_option("--lockstep-timeout-s", options.lockstep_timeout_s, "lockstep: HOLD when no command for this long");
  app.add_option("--feedback-timeout-s", options.feedback_timeout_s,
                 "lockstep: publish actuators/state this long after the SYNC even if cylinders did not answer "
                 "(flagged no feedback; 0 = wait)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--heartbeat-timeout-s", heartbeat_timeout_s, "heartbeat consumer timeout (default 3.5 periods)");
  app.add_option("--tpdo-missing-periods", options.tpdo_missing_periods, "periods without TPDO before an event");
  app.add_option("--bus-load-window-s", options.bus_load_window_s, "bus load averaging window");
  app.add_option("--bus-load-report-s", options.bus_load_report_s, "bus load health event period");
  app.add_option("--duration-s", duration_s, "exit after this many seconds (0: run until a signal)");
  app.add_flag("--json", json, "print counters as one JSON line at exit");
  std::string rpdo_log;
  app.add_option("--rpdo-log", rpdo_log,
                 "write FILE (CSV stamp_ns,seq,sent_realtime_ns) at exit: per command, when the first RPDO set "
                 "carrying it went onto the bus (CLOCK_REALTIME; the report's end-to-end latency)");
  hil::dds::ProcessOptions process_options;  // --dds-profiles, --rt-priority
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  return hil::dds::run_process("actuator_gw", [&] {
    const hil::can::CanConfig config = hil::can::load_can_config(config_path);  // bad file: exit 2
    options.control_period_s =
        period_s.value_or(config.control_period_s.value_or(hil::can::CanConfig::kDefaultControlPeriod_s));
    options.heartbeat_timeout_s = heartbeat_timeout_s > 0.0
                                      ? heartbeat_timeout_s
                                      : hil::can::GatewayOptions::kDefaultHeartbeatTimeoutFactor * config.heartbeat_period_s;
    options.sync_on_command = lockstep;
    const int64_t period_ns = static_cast<int64_t>(std::llround(options.control_period_s * 1e9));

    hil::dds::Process process("actuator_gw", process_options);  // signals, SCHED_FIFO, participant, health
    hil::dds::Reader<hil::msg::ActuatorCommand> commands(process.participant(), hil::dds::topics::kCommand);
    // Lockstep: plant_sim (--actuators can) starts its clock as soon as actuators/state has a writer, so the
    // gateway offers that topic only once a controller publishes mpc/command; otherwise tick 0 would wait
    // for a controller that is still preparing its problem (the mpc creates its writer when ready).
    if (lockstep) {
      spdlog::info("lockstep: waiting for an mpc/command writer before offering actuators/state");
      for (;;) {
        const auto w = process.wait_until([&] { return commands.matched() >= 1; }, kWriterPoll);
        if (w == hil::dds::Process::Wait::kReady) break;
        if (w == hil::dds::Process::Wait::kStopped) return 0;
      }
    }
    hil::dds::Writer<hil::msg::ActuatorState> state_writer(process.participant(), hil::dds::topics::kActuatorState);
    hil::dds::Writer<hil::msg::HealthEvent> cylinder_health_writer(process.participant(),
                                                                  hil::dds::topics::kActuatorHealth);
    HealthPublisher health_publisher(health_sink(process, cylinder_health_writer));
    Publisher out{state_writer, health_publisher};
    // DDS Security: a participant that fails authentication never reaches the bus; say so on system/health.
    hil::dds::RejectionWatch rejections;
    auto report_rejections = [&] {
      if (auto text = rejections.poll(process.participant()))
        out.event({hil::can::HealthSeverity::kError, hil::dds::kHealthParticipantRejected, *text});
    };
    const auto stop = [&process] { return process.stop_requested(); };

    const int64_t t0 = monotonic_ns();
    const int64_t t_end = duration_s > 0.0 ? t0 + static_cast<int64_t>(duration_s * 1e9) : 0;
    uint64_t commands_taken = 0, frames_sent = 0, frames_dropped = 0, frames_received = 0;
    std::string summary;  // CAN mode: the --json counters

    if (cylinders == "ideal") {
      // Ideal actuators (actuator_gw/ideal_cylinders.hpp): the state is the clamped command.
      hil::can::IdealCylinders ideal(config);
      out.event({hil::can::HealthSeverity::kInfo, hil::can::health::kStarted,
                 "actuator_gw started with ideal cylinders (" + std::to_string(ideal.size()) + ")"});
      std::string why;
      while (!stop() && (t_end == 0 || monotonic_ns() < t_end)) {
        report_rejections();
        hil::msg::ActuatorCommand cmd;
        if (!commands.take(cmd, std::chrono::milliseconds(10))) continue;
        ++commands_taken;
        if (auto s = ideal.apply(to_sample(cmd), &why))
          out.publish(*s);
        else
          out.event({hil::can::HealthSeverity::kError, hil::can::health::kCommandRejected, why});
      }
    } else {
      hil::can::Gateway gw(config, options);
      hil::can::SocketCanTransport::Options transport_options;
      transport_options.min_txqueuelen = min_txqueuelen(config, gw.interfaces());
      hil::can::SocketCanTransport bus(gw.interfaces(), transport_options);
      // A command wakes the loop at once (an eventfd set by Fast DDS) instead of a wake-up every millisecond:
      // in the user-mode guest each idle wake-up costs system calls of about 0.1 ms.
      bus.add_wake_fd(commands.data_available_fd());
      std::vector<hil::can::RpdoSent> on_bus;
      if (!rpdo_log.empty()) on_bus.reserve(1 << 16);
      std::optional<hil::can::Gateway::Carried> last_carried;      for (const auto& w : bus.take_warnings())
        out.event({hil::can::HealthSeverity::kWarning, hil::can::health::kTxQueueShort, w.text});
      // Every frame of one loop iteration (reactions to received frames, commands, link checks, the tick) goes
      // into one batch and out with one sendmmsg per interface, in order, at the end of the iteration.
      hil::can::FrameBatch batch(bus.size());
      auto send_batch = [&](int64_t now) {
        batch.flush([&](std::size_t i, const std::vector<hil::can::CanFrame>& frames) {
          hil::can::TransportError err;
          const std::size_t sent = bus.send_batch(i, frames, &err);
          frames_sent += sent;
          if (sent < frames.size()) {
            frames_dropped += frames.size() - sent;
            // A full queue or socket buffer is counted and reported (818); any other failure as before (815).
            if (err.errno_value == ENOBUFS || err.errno_value == EAGAIN || err.errno_value == EWOULDBLOCK)
              gw.on_tx_dropped(err, frames.size() - sent, bus.tx_stats(i), now);
            else
              gw.on_transport_error(err, now);
          }
          return sent;
        });
      };
      auto flush = [&]() {
        report_rejections();
        for (const auto& h : gw.take_health()) out.event(h);
        for (const auto& w : bus.take_warnings())
          out.event({hil::can::HealthSeverity::kWarning, hil::can::health::kTxQueueShort, w.text});
        if (auto s = gw.take_state()) out.publish(*s);
      };
      int64_t now = monotonic_ns();
      batch.add(gw.start(now));
      send_batch(now);
      flush();
      // Ticks on absolute deadlines (tick_schedule.hpp): a late tick is late, the grid stays; only whole lost
      // periods are skipped and counted (health 823, rate-limited; "periods_missed" in --json).
      now = monotonic_ns();
      hil::can::TickSchedule ticks(now + period_ns, period_ns);
      const int64_t realtime_minus_monotonic = hil::can::SocketCanTransport::realtime_now_ns() - monotonic_ns();
      const int64_t grid_realtime_ns = ticks.deadline() + realtime_minus_monotonic;
      int64_t last_link_check = 0;
      int64_t late_sum_ns = 0;
      std::vector<bool> link_was_up(bus.size(), true);
      uint64_t commands_dropped = 0;
      std::vector<hil::can::TransportError> errors;
      while (!stop()) {
        if (t_end > 0 && now >= t_end) break;
        errors.clear();
        const auto received = bus.receive(ticks.wait_ns(now, kMaxWaitNs), &errors);
        // One clock read per iteration (a system call costs ~100 us in the user-mode guest): the reactions to
        // the frames, the commands and the tick of this iteration all use it.
        now = monotonic_ns();
        frames_received += received.size();
        for (const auto& rf : received) batch.add(gw.on_frame(rf, now));
        for (const auto& e : errors) gw.on_transport_error(e, now);
        hil::msg::ActuatorCommand cmd;
        while (commands.take(cmd)) {
          ++commands_taken;
          batch.add(gw.on_command(to_sample(cmd), now));
        }
        const bool tick = ticks.due(now);
        if (tick) {
          // Link state is polled every kLinkCheckNs (system calls are expensive in user-mode-linux); a send to a
          // downed interface fails at once anyway and is reported.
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
            // Samples already queued when a bus comes back were made before the recovery: drop them.
            if (recovered) {
              hil::msg::ActuatorCommand stale;
              while (commands.take(stale)) ++commands_dropped;
            }
          }
          batch.add(gw.tick(now));
          const uint64_t missed = ticks.advance(now);
          late_sum_ns += ticks.last_late_ns();
          // Lockstep: tick() runs only the watchdogs (the SYNCs follow the commands), so a lost period is no event.
          if (missed > 0 && !lockstep) gw.on_missed_periods(missed, ticks.missed(), ticks.last_late_ns(), now);
        }
        const bool sent_any = !batch.empty();
        send_batch(now);
        if (sent_any && !rpdo_log.empty()) {
          const auto carried = gw.carried_command();
          if (carried && carried != last_carried) {
            on_bus.push_back({carried->stamp_ns, carried->seq, hil::can::SocketCanTransport::realtime_now_ns()});
            last_carried = carried;
          }
        }
        flush();
        // After sending and publishing, the clock has moved on: read it again so that the wait ends at the
        // deadline, not later (only when this iteration did work; an idle wake-up costs one read).
        if (sent_any || tick || !received.empty()) now = monotonic_ns();
      }
      for (std::size_t i = 0; i < bus.size(); ++i)
        spdlog::info("bus_load {} {:.2f} %", bus.interface_name(i), gw.bus_load_percent(i));
      std::string error;
      if (!rpdo_log.empty()) {
        if (hil::can::write_rpdo_log(rpdo_log, on_bus, &error))
          spdlog::info("--rpdo-log {}: {} commands", rpdo_log, on_bus.size());
        else
          spdlog::error("--rpdo-log {}: cannot write: {}", rpdo_log, error);
      }
      hil::can::GatewayCounters c;
      c.commands = commands_taken;
      c.frames_sent = frames_sent;
      c.frames_dropped = frames_dropped;
      c.frames_received = frames_received;
      c.frames_rejected = gw.rejected_frames();
      c.commands_dropped_at_recovery = commands_dropped;
      c.syncs = gw.sync_count();
      c.states = out.state_count;
      c.health_events = out.health_count;
      c.bus_load_percent = gw.bus_load_percent(0);
      c.ticks = ticks.ticks();
      c.periods_missed = ticks.missed();
      c.tick_late_mean_us =
          ticks.ticks() > 0 ? 1e-3 * static_cast<double>(late_sum_ns) / static_cast<double>(ticks.ticks()) : 0.0;
      c.tick_late_max_us = 1e-3 * static_cast<double>(ticks.max_late_ns());
      c.period_ns = period_ns;
      c.tick_grid_realtime_ns = grid_realtime_ns;
      for (std::size_t i = 0; i < bus.size(); ++i) {
        const auto& t = bus.tx_stats(i);
        c.tx.push_back({bus.interface_name(i), t.sent, t.dropped_enobufs, t.dropped_eagain, t.dropped_other,
                        bus.tx_queue(i).txqueuelen, bus.tx_queue(i).txqueuelen_at_open});
      }
      summary = hil::can::to_json(c);
    }
    health_publisher.flush(std::chrono::milliseconds(2000));
    if (health_publisher.dropped() > 0)
      spdlog::warn("{} health events dropped (queue full: system/health writer blocked)", health_publisher.dropped());
    cylinder_health_writer.wait_for_acknowledgments(std::chrono::milliseconds(500));
    state_writer.wait_for_acknowledgments(std::chrono::milliseconds(500));
    // The counters (CAN mode) as the last line of stdout, after system/health is flushed.
    process.finish_without_event(summary, json && !summary.empty(), std::chrono::milliseconds(500));
    return 0;
  });
}
