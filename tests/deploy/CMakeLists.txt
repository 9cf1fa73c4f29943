hil_add_test(recorder_test SOURCES recorder_test.cpp DEPS hil_record hil_dds LABELS deploy TIMEOUT 120)
add_dependencies(recorder_test hil-recorder)
hil_add_test(launcher_test SOURCES launcher_test.cpp LABELS deploy TIMEOUT 600)
add_dependencies(launcher_test hil-recorder mpc plant_sim estimator)
