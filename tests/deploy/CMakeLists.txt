hil_add_test(recorder_test SOURCES recorder_test.cpp DEPS hil_record hil_dds LABELS deploy TIMEOUT 120)
add_dependencies(recorder_test hil-recorder)
