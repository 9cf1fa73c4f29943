# Multi-process integration tests of the whole loop (real processes over DDS, started through hil-launch).
# (The paper's comparison in closed loop is the ctest scenario_paper_comparison, tests/scenarios.)

# The closed loop over CAN (labels vcan, hil): ideal-truth natively, can-truth with its rig in a user-mode guest
# (actuator_gw + cylinder_sim on vcan0); the CAN run withdraws within 10 % of the ideal one.
hil_add_test(can_closed_loop_test SOURCES can_closed_loop_test.cpp
  DEPS hil_record LABELS vcan hil integration TIMEOUT 1200)
add_dependencies(can_closed_loop_test hil-recorder mpc plant_sim estimator actuator_gw cylinder_sim)
# One user-mode-linux guest at a time: two guests on 2 cores starve each other's 100 ms heartbeats.
hil_vcan_test(can_closed_loop_test)
