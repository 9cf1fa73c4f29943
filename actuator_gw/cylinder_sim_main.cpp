// cylinder_sim: the configured hydraulic cylinders as CANopen nodes on SocketCAN interfaces.
//
//   cylinder_sim --building deploy/buildings/paper-6storey.toml [--interface vcan0] [--no-dds]
//   (--config is the same option under its old name; docs/actuator_gw.md)
//
// Options and wiring: the nodes, their stepping (one control period of force dynamics per SYNC, so they run
// in lockstep with whoever sends SYNC) and the faults of system/fault (stuck, pressure_loss, silent, clear;
// duration_s > 0 clears again) are CylinderSimLoop's (actuator_gw/cylinder_sim_loop.hpp, which lists its ports
// and rules), the topics CylinderSimDdsIo's (actuator_gw/cylinder_sim_dds_io.hpp), the start-up and end
// hil::dds::Process's (idl/process_startup.hpp). Runs until SIGINT/SIGTERM (or --duration-s); the "finished"
// event carries the counters. Stroke is not simulated: TPDO1 reports --stroke-m (default 0). Exit codes
// (idl/registry.hpp): 0 done, 1 a runtime error (an interface that cannot be opened, ...), 2 a bad command
// line or configuration file.
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "actuator_gw/can_codec.hpp"
#include "actuator_gw/can_process.hpp"
#include "actuator_gw/cylinder_sim_dds_io.hpp"
#include "actuator_gw/cylinder_sim_loop.hpp"
#include "actuator_gw/socketcan_transport.hpp"
#include "idl/cli_parse.hpp"
#include "idl/process_startup.hpp"
#include "idl/realtime.hpp"

int main(int argc, char** argv) {
  namespace can = hil::can;
  hil::init_logging("cylinder_sim");
  CLI::App app{"cylinder_sim: simulated hydraulic cylinders as CANopen nodes (see docs/actuator_gw.md)"};
  std::string config_path;
  bool no_dds = false;
  bool all_can_ids = false;
  can::CylinderSimOptions o;
  can::add_building_option(app, config_path);
  app.add_option("--interface", o.only_interfaces, "simulate only the cylinders on these interfaces");
  app.add_option("--period-s", o.control_period_s, "control period advanced per SYNC (default: the file's, else 0.01)");
  app.add_option("--time-constant-s", o.time_constant_s, "force time constant of every cylinder (default 0.005)");
  app.add_option("--rate-limit-N-per-s", o.rate_limit_N_per_s, "force rate limit of every cylinder (default 2e7)");
  app.add_option("--stroke-m", o.stroke_m, "stroke reported in TPDO1 (stroke is not simulated)");
  app.add_option("--rpdo-timeout-syncs", o.rpdo_timeout_syncs, "node-side watchdog, SYNCs without RPDO (0: off)");
  app.add_option("--duration-s", o.duration_s, "exit after this many seconds (0: run until a signal)");
  app.add_flag("--no-dds", no_dds, "no DDS (no fault commands, no health events)");
  app.add_flag("--all-can-ids", all_can_ids,
               "receive every CAN id (default: a kernel filter on NMT, SYNC and the simulated nodes' RPDO1, as a "
               "node's controller filters)");
  hil::dds::ProcessOptions process_options;  // --dds-profiles, --rt-priority
  hil::dds::add_process_options(app, process_options, /*with_profiles=*/true);
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;

  return hil::dds::run_process("cylinder_sim", [&] {
    const can::CanConfig config = can::load_can_config(config_path);  // bad file: exit 2
    can::CylinderSimLoop loop(config, o);
    can::SocketCanTransport::Options bus_options;
    if (!all_can_ids) {
      std::vector<uint8_t> nodes;
      for (std::size_t i = 0; i < loop.size(); ++i) nodes.push_back(loop.node(i).config().node_id);
      bus_options.accept = can::node_accept_filters(nodes);
    }
    can::SocketCanTransport bus(loop.interfaces(), bus_options);
    // --no-dds: no participant (the signals still stop the run; --rt-priority still applies); else the Process
    // with its health reporter (which enters real time itself).
    std::unique_ptr<hil::dds::Process> process;
    if (!no_dds) process = std::make_unique<hil::dds::Process>("cylinder_sim", process_options);
    else hil::rt::enter_realtime_logged(process_options.rt_priority);
    can::CylinderSimDdsIo io(process.get(), bus);
    io.finish(loop.run(bus, io));  // the finished event, system/health flushed
    return 0;
  });
}
