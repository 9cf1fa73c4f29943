# tests of actuator_gw (see tests/CMakeLists.txt for the convention)
hil_add_test(can_codec_test SOURCES can_codec_test.cpp DEPS hil_can_codec UNIT)
hil_add_test(device_state_machine_test SOURCES device_state_machine_test.cpp DEPS hil_can_codec UNIT)

# Fuzzing (cmake/HilHelpers.cmake, hil_add_fuzz): can_codec_replay_test replays the corpus in every build;
# can_codec_fuzz_test runs libFuzzer (ASan + UBSan) for HIL_FUZZ_SECONDS in the sanitizer build (clang).
hil_add_fuzz(can_codec
  ENTRY ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/can_codec_fuzz.cpp
  LIBS hil_can_codec
  CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)

hil_add_test(cylinder_node_test SOURCES cylinder_node_test.cpp DEPS hil_cylinder UNIT)
hil_add_test(gateway_test SOURCES gateway_test.cpp DEPS hil_gateway hil_cylinder UNIT)
hil_add_test(frame_batch_test SOURCES frame_batch_test.cpp DEPS hil_can_loop UNIT)
# The bus log's lines (can_log, actuator_gw/can_log_format.hpp) as candump -L writes them.
hil_add_test(can_log_format_test SOURCES can_log_format_test.cpp DEPS hil_can_log UNIT)
hil_add_test(tick_schedule_test SOURCES tick_schedule_test.cpp DEPS hil_can_loop UNIT)
hil_add_test(sync_phase_lock_test SOURCES sync_phase_lock_test.cpp DEPS hil_can_loop UNIT)

# vcan HIL tests: the real processes on a real vcan, through deploy/vcan-run (native vcan or user-mode-linux).
hil_add_executable(vcan_hil_test SOURCES vcan_hil_test.cpp
  DEPS hil_gateway hil_can_transport hil_dds GTest::gtest GTest::gtest_main)
add_dependencies(vcan_hil_test actuator_gw cylinder_sim)
add_test(NAME vcan_hil_test COMMAND ${CMAKE_SOURCE_DIR}/deploy/vcan-run $<TARGET_FILE:vcan_hil_test>
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(vcan_hil_test PROPERTIES TIMEOUT 600 LABELS "vcan;hil"
  ENVIRONMENT "HIL_SOURCE_DIR=${CMAKE_SOURCE_DIR};HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
hil_vcan_test(vcan_hil_test)
hil_add_test(can_config_test SOURCES can_config_test.cpp DEPS hil_can_config UNIT)
hil_add_test(async_publisher_test SOURCES async_publisher_test.cpp DEPS Threads::Threads UNIT TSAN)
hil_add_test(can_process_test SOURCES can_process_test.cpp DEPS hil_can_process hil_gateway hil_cylinder UNIT)
# The two processes' loops on a simulated clock and an in-process bus (actuator_gw/gateway_loop.hpp,
# actuator_gw/cylinder_sim_loop.hpp).
hil_add_test(gateway_loop_test SOURCES gateway_loop_test.cpp DEPS hil_gateway_loop hil_cylinder UNIT)
hil_add_test(cylinder_sim_loop_test SOURCES cylinder_sim_loop_test.cpp DEPS hil_cylinder_sim UNIT)
