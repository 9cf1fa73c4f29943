// actuator_gw: mpc/command -> CAN RPDOs and SYNC; CAN TPDOs -> actuators/state; faults -> system/health.
// Options and wiring (docs/actuator_gw.md): the gateway's rules are Gateway (actuator_gw/gateway.hpp), the
// process's loop GatewayLoop (actuator_gw/gateway_loop.hpp, which lists its ports and rules: the lockstep
// start-up, ticks, link checks, reports), its topics and sockets GatewayDdsIo (actuator_gw/gateway_dds_io.hpp),
// the start-up and end hil::dds::Process (idl/process_startup.hpp). --cylinders ideal: no CAN, every valid
// command is the state (actuator_gw/ideal_cylinders.hpp). Runs until SIGINT/SIGTERM (or --duration-s); the
// "finished" event carries the counters, with --json (CAN mode) also the last line of stdout. Exit codes
// (idl/registry.hpp): 0 done, 1 a runtime error (a CAN interface that cannot be opened, ...), 2 a bad command
// line or configuration file.
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/can_process.hpp"
#include "actuator_gw/cylinder_group.hpp"
#include "actuator_gw/gateway_dds_io.hpp"
#include "actuator_gw/gateway_loop.hpp"
#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"

int main(int argc, char** argv) {
  namespace can = hil::can;
  hil::init_logging("actuator_gw");
  CLI::App app{"actuator_gw: SocketCAN gateway between mpc/command and the cylinders (see docs/actuator_gw.md)"};
  std::string config_path, cylinders = "can";
  std::optional<double> period_s;
  double heartbeat_timeout_s = 0.0;
  bool json = false;
  bool all_can_ids = false;
  can::GatewayOptions options;
  can::GatewayLoopConfig lc;
  std::vector<std::string> interfaces;
  can::add_building_option(app, config_path);
  app.add_option("--interface", interfaces,
                 "drive only the building's cylinders on these interfaces (one gateway of several): their forces "
                 "from mpc/command, their state on actuators/state at the building's width, the other cylinders "
                 "marked not carried (docs/actuator_gw.md, \"Several gateways\"; default: every interface)");
  app.add_option("--cylinders", cylinders, "can: cylinders on CAN; ideal: no CAN, commands are the forces")
      ->check(CLI::IsMember({"can", "ideal"}));
  app.add_option("--period-s", period_s, "control period (default: the file's, else 0.01 s)");
  app.add_flag("--lockstep", options.sync_on_command, "one SYNC per command sample instead of a periodic SYNC");
  app.add_option("--lockstep-timeout-s", options.lockstep_timeout_s, "lockstep: HOLD when no command for this long");
  app.add_option("--feedback-timeout-s", options.feedback_timeout_s,
                 "lockstep: publish actuators/state this long after the SYNC even if cylinders did not answer "
                 "(flagged no feedback; 0 = wait)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--heartbeat-timeout-s", heartbeat_timeout_s, "heartbeat consumer timeout (default 3.5 periods)");
  app.add_option("--tpdo-missing-periods", options.tpdo_missing_periods, "periods without TPDO before an event");
  app.add_option("--bus-load-window-s", options.bus_load_window_s, "bus load averaging window");
  app.add_option("--bus-load-report-s", options.bus_load_report_s, "bus load health event period");
  app.add_option("--duration-s", lc.duration_s, "exit after this many seconds (0: run until a signal)");
  app.add_flag("--json", json, "print counters as one JSON line at exit");
  app.add_flag("--all-can-ids", all_can_ids,
               "receive every CAN id (default: only the protocol's COB-ID ranges, a kernel filter; ids outside "
               "them neither wake the loop nor count in the bus load)");
  app.add_option("--rpdo-log", lc.rpdo_log_path,
                 "write FILE (CSV stamp_ns,seq,sent_realtime_ns,source_realtime_ns,reception_realtime_ns,"
                 "taken_realtime_ns) at exit: per command taken, when the mpc wrote it, when this host received "
                 "it, when the loop took it and when the first RPDO set carrying it went onto the bus (0: never; "
                 "CLOCK_REALTIME; the report's end-to-end latency)");
  std::string sync_phase_lock = "on";
  double sync_margin_ms = 1e-6 * static_cast<double>(lc.phase_lock.margin_ns);
  app.add_option("--sync-phase-lock", sync_phase_lock,
                 "periodic mode: on (move the SYNC grid, at most 0.5 ms a period, so that commands arrive about "
                 "--sync-margin-ms before their SYNC) | off (the grid runs free; docs/actuator_gw.md, \"SYNC phase lock\")")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  app.add_option("--sync-margin-ms", sync_margin_ms, "periodic mode, phase lock on: wanted time from a command's arrival to its SYNC")
      ->check(CLI::Range(0.0, 4.0))
      ->capture_default_str();
  hil::dds::ProcessOptions process_options;  // --dds-profiles, --rt-priority
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  lc.cylinders = cylinders == "ideal" ? can::GatewayLoopConfig::Cylinders::kIdeal : can::GatewayLoopConfig::Cylinders::kCan;
  lc.sync_phase_lock = sync_phase_lock == "on";
  lc.phase_lock.margin_ns = static_cast<int64_t>(std::llround(sync_margin_ms * 1e6));

  return hil::dds::run_process("actuator_gw", [&] {
    const can::CanConfig config = can::load_can_config(config_path);  // bad file: exit 2
    options.control_period_s = period_s.value_or(config.control_period_s.value_or(can::CanConfig::kDefaultControlPeriod_s));
    options.heartbeat_timeout_s = heartbeat_timeout_s > 0.0
                                      ? heartbeat_timeout_s
                                      : can::GatewayOptions::kDefaultHeartbeatTimeoutFactor * config.heartbeat_period_s;
    std::optional<can::CylinderGroup> group;  // --interface: one gateway of several
    if (!interfaces.empty()) group.emplace(config, interfaces);  // an interface without cylinders: exit 2
    can::GatewayLoop loop(group ? group->config() : config, options, lc);
    hil::dds::Process process("actuator_gw", process_options);  // signals, SCHED_FIFO, participant, health
    can::GatewayDdsIo io(process);
    if (!all_can_ids) io.set_accept_filters(can::master_accept_filters());
    std::optional<can::GroupGatewayIo> group_io;
    if (group) group_io.emplace(io, *group);
    const can::GatewaySummary summary = group_io ? loop.run(*group_io) : loop.run(io);
    if (summary.end == can::GatewaySummary::End::kNotStarted) return 0;  // stopped in the lockstep start-up wait
    io.close();  // system/health's publisher thread, actuators/state and actuators/health flushed
    const bool can_mode = lc.cylinders == can::GatewayLoopConfig::Cylinders::kCan;
    process.finish(summary.stamp_ns(), can::health::kFinished, summary.to_json(), json && can_mode);
    return 0;
  });
}
