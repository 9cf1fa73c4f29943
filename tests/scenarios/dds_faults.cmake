# DDS-side fault scenarios: hil_add_scenario_test(...) lines (see CMakeLists.txt). Native (no CAN), lockstep,
# seeded; each run is about 20-30 s of wall time (docs/launcher.md, "Fault scenarios: sensors, processes and topics").
hil_add_scenario_test(sensor_spikes deploy/scenarios/faults/sensor-spikes.toml TIMEOUT 600)
hil_add_scenario_test(sensor_dropout deploy/scenarios/faults/sensor-dropout.toml TIMEOUT 600)
hil_add_scenario_test(estimator_restart deploy/scenarios/faults/estimator-restart.toml TIMEOUT 600)
hil_add_scenario_test(mpc_freeze deploy/scenarios/faults/mpc-freeze.toml TIMEOUT 600)
# The same freeze with plant_sim in real time: the expired command is detected (5009) within 35 ms.
hil_add_scenario_test(mpc_freeze_realtime deploy/scenarios/faults/mpc-freeze-realtime.toml REALTIME TIMEOUT 600)
hil_add_scenario_test(rogue_samples deploy/scenarios/faults/rogue-samples.toml TIMEOUT 600)
