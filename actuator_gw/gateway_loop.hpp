#pragma once
// GatewayLoop: the actuator_gw process's loop, independent of DDS and of sockets: when the outputs are
// offered, how commands, received frames, link checks and ticks become frames on the bus, state samples and
// health events, and the end-of-run reports. The gateway's rules themselves (what reaches the bus) are
// Gateway's (actuator_gw/gateway.hpp). The process (actuator_gw_main.cpp) plugs DDS and SocketCAN in through
// GatewayIo (actuator_gw/gateway_dds_io.hpp); the unit tests (tests/actuator_gw/gateway_loop_test.cpp) plug
// in a simulated clock and an in-process bus with simulated nodes.
//
// Ports (GatewayIo; every call comes from the loop's thread):
//   in:  await_command_writer  lockstep start-up: has mpc/command a writer (waits up to the timeout)
//        take_command          mpc/command (ActuatorCommand as CommandSample; waits up to the timeout, 0: not)
//        drop_queued_commands  mpc/command: takes and forgets what is queued (returns how many)
//        participant_rejected  DDS Security: the text of a remote participant that failed authentication
//        open_bus              the CAN interfaces (CanBus, actuator_gw/can_bus.hpp), opened once, after the
//                              start-up wait; a command arriving must end the bus's receive wait
//   out: open_outputs          creates the actuators/state and actuators/health writers (once, after the wait)
//        publish_state         actuators/state (ActuatorState)
//        publish_health        system/health (and actuators/health when it names cylinders), host-clock stamp
//        report_started        the "started" event (kStarted, stamp 0, as every process's)
//   clock and stop: now_ns (CLOCK_MONOTONIC), realtime_ns (CLOCK_REALTIME, the clock of the kernel's rx
//        stamps and of the RPDO log), stop_requested (SIGINT/SIGTERM)
//
// Lifecycle: construct with the configuration; run(io) once. It returns the summary when the Io requests
// the stop or duration_s has passed (a monotonic duration from the start of the loop). The caller flushes the
// Io's writers and reports kFinished with GatewaySummary::to_json() (stamped stamp_ns()); with End::kNotStarted
// (a stop during the lockstep start-up wait) nothing was started and nothing is reported.
//
// Rules (each one tested in gateway_loop_test.cpp):
//   start-up  Lockstep: plant_sim (--actuators can) starts its clock as soon as actuators/state has a writer,
//             so the outputs are offered (open_outputs) and the bus is opened only once mpc/command has a
//             writer (await_command_writer, kWriterPoll at a time; a stop ends the wait: kNotStarted).
//             Then "started": ideal mode at once, CAN mode after NMT start went out (Gateway::start).
//   ideal     (cylinders = kIdeal) No CAN: every command is taken (waiting up to kIdealWait) and its clamped
//             forces are the state (actuator_gw/ideal_cylinders.hpp); a rejected one is kCommandRejected.
//   iteration (CAN) One iteration: wait for frames until the next tick's deadline (at most kMaxWait; a
//             command wakes it), read the clock once, hand every received frame, transport error and queued
//             command to the Gateway, then at a due tick the link check and Gateway::tick, then send every
//             frame of the iteration (one batch per interface, actuator_gw/frame_batch.hpp), then publish
//             health and state. After an iteration that did work the clock is read again.
//   ticks     On absolute deadlines (actuator_gw/tick_schedule.hpp), the first one period after the start;
//             whole lost periods are skipped and counted, and reported (on_missed_periods) in periodic mode
//             only (in lockstep the SYNCs follow the commands).
//   links     At a due tick, at most every kLinkCheck: the bus is maintained and every interface's IFF_UP
//             handed to the Gateway. When one came back up, the commands still queued were made before the
//             recovery: in periodic mode they are dropped (counted, commands_dropped_at_recovery), never sent;
//             in lockstep each is still answered, as HOLD with its SYNC and state (the Gateway sends no command
//             made before a recovery), because the plant waits for every tick's actuators/state.
//   send      Frames the bus did not take: ENOBUFS / EAGAIN are on_tx_dropped (818), any other error
//             on_transport_error (815); both counted (frames_dropped).
//   reports   Every health report and the bus's set-up warnings (kTxQueueShort) are published and counted
//             (health_events, "started" included); with rpdo_log_path, per command the realtime clock just
//             after the first batch carrying its setpoints went out (Gateway::carried_command), written as
//             CSV at the end (actuator_gw/gateway_report.hpp; a file that cannot be written is logged, not
//             fatal); the bus load of every interface is logged at the end.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/can_bus.hpp"
#include "actuator_gw/can_config.hpp"
#include "actuator_gw/gateway.hpp"
#include "actuator_gw/gateway_report.hpp"
#include "actuator_gw/health_codes.hpp"
#include "actuator_gw/sync_phase_lock.hpp"

namespace hil::can {

struct GatewayLoopConfig {
  enum class Cylinders { kCan, kIdeal };
  Cylinders cylinders = Cylinders::kCan;
  double duration_s = 0.0;     // stop after this long (0: until the Io requests the stop)
  std::string rpdo_log_path;   // CAN mode: write the RPDO log here at the end (empty: none)
  // Periodic CAN mode: move the SYNC grid to the commands' arrival (actuator_gw/sync_phase_lock.hpp;
  // --sync-phase-lock, --sync-margin-ms). Off: the grid runs free from the start.
  bool sync_phase_lock = true;
  SyncPhaseLockOptions phase_lock;
};

inline constexpr int64_t kMaxWaitNs = 50'000'000;    // longest wait between ticks; commands wake the loop
inline constexpr int64_t kLinkCheckNs = 50'000'000;  // IFF_UP polled at most this often (system calls cost)
inline constexpr std::chrono::milliseconds kWriterPoll{1000};  // lockstep start-up: one wait for a writer
inline constexpr std::chrono::milliseconds kIdealWait{10};      // ideal mode: one wait for a command

// What the loop needs from the outside (see the port list above).
class GatewayIo {
 public:
  virtual ~GatewayIo() = default;
  virtual bool await_command_writer(std::chrono::milliseconds timeout) = 0;
  virtual bool take_command(CommandSample& command, std::chrono::milliseconds timeout) = 0;
  virtual uint64_t drop_queued_commands() = 0;
  virtual std::optional<std::string> participant_rejected() = 0;
  // The interfaces in Gateway::interfaces() order; min_txqueuelen: what each interface's tx queue must hold.
  virtual CanBus& open_bus(const std::vector<std::string>& interfaces, int min_txqueuelen) = 0;
  virtual void open_outputs() = 0;
  virtual void publish_state(const StateSample& state) = 0;
  virtual void publish_health(const HealthReport& report) = 0;
  virtual void report_started(const std::string& text) = 0;
  virtual int64_t now_ns() = 0;
  virtual int64_t realtime_ns() = 0;
  virtual bool stop_requested() = 0;
  // The smallest (reception - source) CLOCK_REALTIME of the commands taken (idl/dds.hpp,
  // Reader::min_clock_delta_ns): the mpc host's clock to this one's plus the shortest transit; nullopt when none.
  // Pure like the rest, so that a wrapper (GroupGatewayIo) cannot lose it to a default.
  virtual std::optional<int64_t> command_clock_delta_min_ns() = 0;
};

struct GatewaySummary {
  enum class End { kStopped, kDuration, kNotStarted };
  End end = End::kStopped;
  GatewayLoopConfig::Cylinders cylinders = GatewayLoopConfig::Cylinders::kCan;
  GatewayCounters counters;      // CAN mode: the --json counters (ideal: commands, states, health_events only)
  uint64_t commands_rejected = 0;  // ideal mode
  std::vector<RpdoSent> rpdo_sent;  // with rpdo_log_path
  std::optional<uint64_t> newest_command_stamp_ns;  // simulation time of the newest command taken
  // The finished event's stamp: the newest command's stamp (simulation time, as the mpc stamps its summary
  // with the last state it answered), 0 before any.
  uint64_t stamp_ns() const { return newest_command_stamp_ns.value_or(0); }
  // CAN mode: to_json(counters) (actuator_gw/gateway_report.hpp; the --json line). Ideal mode:
  // {"cylinders":"ideal","commands":..,"commands_rejected":..,"states":..,"health_events":..}.
  std::string to_json() const;
};

// The tx queue an interface needs: its largest burst of one iteration (one RPDO1 per cylinder and the SYNC,
// or NMT start for every node), twice over, and at least 64 frames.
int min_txqueuelen(const CanConfig& config, const std::vector<std::string>& interfaces);

class GatewayLoop final {
 public:
  // options.sync_on_command is lockstep. The Gateway is made in run() (CAN mode), as the bus is opened.
  GatewayLoop(CanConfig config, GatewayOptions options, GatewayLoopConfig loop_config);
  GatewayLoop(const GatewayLoop&) = delete;
  GatewayLoop& operator=(const GatewayLoop&) = delete;

  GatewaySummary run(GatewayIo& io);

 private:
  bool lockstep() const { return options_.sync_on_command; }
  void health(GatewayIo& io, const HealthReport& report);
  void report_rejections(GatewayIo& io);
  void take_command_stamp(const CommandSample& command);
  void publish(GatewayIo& io, const StateSample& state);
  void run_ideal(GatewayIo& io, int64_t t_end);
  void run_can(GatewayIo& io, int64_t t_end);

  CanConfig config_;
  GatewayOptions options_;
  GatewayLoopConfig loop_config_;
  GatewaySummary summary_;
};

}  // namespace hil::can
