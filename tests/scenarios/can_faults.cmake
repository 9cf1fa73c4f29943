# CAN-side fault scenarios: hil_add_scenario_test(... VCAN) lines (see CMakeLists.txt). Each runs the paper's
# tower over CAN in lockstep (1 s simulated), the rig (actuator_gw, cylinder_sim, vcan0) in a user-mode guest
# host and the rest natively (docs/rig-guest.md); 20-60 s each. What each must show is in the header of its
# file (deploy/scenarios/faults/).
hil_add_scenario_test(cylinder_stuck deploy/scenarios/faults/cylinder-stuck.toml VCAN TIMEOUT 900)
# The bus log of that run (OUT/can/vcan0.log, candump -L beside the record; deploy/launcher/hil/buslog.py) read
# with python3-can, decoded with python3-canmatrix through actuator_gw/hil_cylinders.dbc and checked against
# actuators/state in its record (tests/deploy/bus_log_test.py): no run of its own, about a second.
set_tests_properties(scenario_cylinder_stuck PROPERTIES FIXTURES_SETUP bus_log_cylinder_stuck)
add_test(NAME bus_log_cylinder_stuck
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/deploy/bus_log_test.py ${CMAKE_BINARY_DIR}/scenario-out/cylinder_stuck
          ${PROJECT_SOURCE_DIR}/deploy/buildings/paper-6storey.toml)
set_tests_properties(bus_log_cylinder_stuck PROPERTIES LABELS "scenario;vcan" TIMEOUT 60
                     FIXTURES_REQUIRED bus_log_cylinder_stuck)
hil_add_scenario_test(cylinder_silent deploy/scenarios/faults/cylinder-silent.toml VCAN TIMEOUT 900)
hil_add_scenario_test(can_down deploy/scenarios/faults/can-down.toml VCAN TIMEOUT 900)
hil_add_scenario_test(can_error_frames deploy/scenarios/faults/can-error-frames.toml VCAN TIMEOUT 900)
hil_add_scenario_test(can_flood deploy/scenarios/faults/can-flood.toml VCAN TIMEOUT 900)
hil_add_scenario_test(command_loss deploy/scenarios/faults/command-loss.toml VCAN TIMEOUT 900)
# The default scenario (can-estimator.toml) across two hosts: controller and rig in network namespaces of their
# own (veth + bridge, DDS over UDP), vcan0 moved into the rig's; the same assertions (issue 9).
hil_add_scenario_test(two_hosts deploy/scenarios/two-hosts.toml VCAN TIMEOUT 900)
# The closed loop over CAN in real time (deploy/scenarios/can-realtime.toml): the rig (actuator_gw periodic,
# cylinder_sim, vcan0) in a user-mode guest host of its own, plant_sim --mode realtime and the mpc on this
# host; one guest boot, alone on the machine (docs/rig-guest.md).
hil_add_scenario_test(can_realtime deploy/scenarios/can-realtime.toml VCAN REALTIME TIMEOUT 300)
# The main job (deploy/hil run): the same loop with the MHE estimator (deploy/scenarios/can-estimator-realtime.toml;
# docs/rig-guest.md, "The main job in real time: the count").
hil_add_scenario_test(can_estimator_realtime deploy/scenarios/can-estimator-realtime.toml VCAN REALTIME TIMEOUT 300)
# One of the real-time fault scenarios (deploy/scenarios/faults/*-can-realtime.toml, wall-clock detection bounds;
# docs/realtime.md, "Faults in real time"): A05 silent with the CAN loop in real time. The other five
# (cylinder-stuck, can-down, can-flood, mpc-freeze, command-loss) are run by hand.
hil_add_scenario_test(cylinder_silent_realtime deploy/scenarios/faults/cylinder-silent-can-realtime.toml VCAN REALTIME
                      TIMEOUT 300)
