# actuator_gw: the CAN side of the testbench (docs/actuator_gw.md, docs/can-protocol.md).
#   hil_can_codec      protocol frames, encoding/decoding, device state machine (pure, no sockets)
#   hil_can_transport  SocketCAN raw sockets (kernel API only)
#   hil_cylinder       cylinder force dynamics, the simulated CANopen node, what a fault command asks (pure)
#   hil_can_config     which cylinders sit where (cylinder file or building file)
#   hil_gateway        the gateway's logic: commands -> RPDO/SYNC, TPDO -> state, watchdogs, health; the ideal
#                      cylinders of --cylinders ideal; the end-of-run counters and RPDO log (pure)
#   hil_can_loop       what the processes' loops share: per-interface frame batches, absolute tick deadlines (pure)
#   hil_can_process    what the two mains share: --building (alias --config)
#   hil_gateway_loop   actuator_gw's loop behind its ports (GatewayIo, CanBus): start-up, ticks, links, reports (pure)
#   hil_cylinder_sim   cylinder_sim's loop behind its ports (CylinderSimIo, CanBus): nodes, stepping, faults (pure)
#   hil_can_dds_io     the two loops' ports over DDS (hil::dds::Process) and SocketCAN
# The mains are options and wiring; they start and end through hil_process_startup (idl/process_startup.hpp).
hil_add_library(hil_can_codec SOURCES can_codec.cpp device_state_machine.cpp)
hil_add_library(hil_can_transport SOURCES socketcan_transport.cpp DEPS hil_can_codec)
hil_add_library(hil_cylinder SOURCES cylinder_dynamics.cpp cylinder_node.cpp cylinder_faults.cpp DEPS hil_can_codec)
hil_add_library(hil_can_config SOURCES can_config.cpp DEPS hil_cylinder hil_model tomlplusplus::tomlplusplus)
hil_add_library(hil_gateway SOURCES gateway.cpp ideal_cylinders.cpp gateway_report.cpp
  DEPS hil_can_codec hil_can_config hil_idl_headers nlohmann_json::nlohmann_json spdlog::spdlog)
hil_add_library(hil_can_loop SOURCES frame_batch.cpp tick_schedule.cpp sync_phase_lock.cpp)
hil_add_library(hil_can_process SOURCES can_process.cpp DEPS hil_can_config hil_idl_headers CLI11::CLI11)
hil_add_library(hil_gateway_loop SOURCES gateway_loop.cpp cylinder_group.cpp
  DEPS hil_gateway hil_can_loop hil_idl_headers nlohmann_json::nlohmann_json spdlog::spdlog)
hil_add_library(hil_cylinder_sim SOURCES cylinder_sim_loop.cpp
  DEPS hil_cylinder hil_can_config hil_can_loop hil_idl_headers nlohmann_json::nlohmann_json spdlog::spdlog)
hil_add_library(hil_can_dds_io SOURCES gateway_dds_io.cpp cylinder_sim_dds_io.cpp
  DEPS hil_gateway_loop hil_cylinder_sim hil_can_transport hil_process_startup hil_dds Threads::Threads
       spdlog::spdlog)

hil_add_executable(actuator_gw SOURCES actuator_gw_main.cpp
  DEPS hil_can_dds_io hil_can_process hil_process_startup CLI11::CLI11)
hil_add_executable(cylinder_sim SOURCES cylinder_sim_main.cpp
  DEPS hil_can_dds_io hil_can_process hil_process_startup CLI11::CLI11)

# can_flood: foreign frames at a share of the bus's bit rate, one sendmmsg() per batch (the fault can_flood).
hil_add_executable(can_flood SOURCES can_flood.cpp DEPS CLI11::CLI11)

# can_log: the launcher's bus log (deploy/launcher/hil/buslog.py) in candump's log format, read with recvmmsg()
# in batches and written once per batch (candump makes one or two system calls per frame). hil_can_log: the
# line format alone (pure).
hil_add_library(hil_can_log SOURCES can_log_format.cpp DEPS hil_can_codec)
hil_add_executable(can_log SOURCES can_log.cpp DEPS hil_can_log hil_can_transport hil_idl_headers CLI11::CLI11)

hil_add_bench(bench_gateway SOURCES bench_gateway.cpp
  DEPS hil_can_config hil_can_transport hil_dds nlohmann_json::nlohmann_json CLI11::CLI11)
add_dependencies(bench_gateway actuator_gw cylinder_sim)
