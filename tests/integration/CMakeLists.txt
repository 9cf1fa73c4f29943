# Multi-process integration tests of the whole loop (real processes over DDS, started through hil-launch).
hil_add_test(closed_loop_comparison_test SOURCES closed_loop_comparison_test.cpp
  DEPS hil_mpc_ocp hil_model hil_record LABELS integration TIMEOUT 900)
add_dependencies(closed_loop_comparison_test hil-recorder mpc plant_sim estimator)
