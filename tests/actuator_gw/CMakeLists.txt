# tests of actuator_gw (see tests/CMakeLists.txt for the convention)
hil_add_test(can_codec_test SOURCES can_codec_test.cpp DEPS hil_can_codec)
hil_add_test(device_state_machine_test SOURCES device_state_machine_test.cpp DEPS hil_can_codec)

# Fuzzing. The corpus replay runs in every ctest build with the normal compiler; the libFuzzer binary is
# built with clang++ (Debian clang + libclang-rt-14-dev) when it is installed and runs for a bounded time.
hil_add_executable(can_codec_fuzz_replay_test
  SOURCES fuzz/can_codec_fuzz.cpp fuzz/can_codec_fuzz_replay.cpp DEPS hil_can_codec)
add_test(NAME can_codec_fuzz_replay_test COMMAND can_codec_fuzz_replay_test ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)

option(HIL_FUZZ "Build the libFuzzer target of the CAN codec with clang++ and run it from ctest" ON)
set(HIL_FUZZ_SECONDS 20 CACHE STRING "Seconds the libFuzzer ctest runs the CAN codec fuzzer")
find_program(HIL_CLANGXX NAMES clang++ clang++-14)
if(HIL_FUZZ AND HIL_CLANGXX)
  set(_fuzz_sources
    ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/can_codec_fuzz.cpp
    ${CMAKE_SOURCE_DIR}/actuator_gw/can_codec.cpp
    ${CMAKE_SOURCE_DIR}/actuator_gw/device_state_machine.cpp)
  set(_fuzzer ${CMAKE_BINARY_DIR}/bin/can_codec_fuzzer)
  add_custom_command(OUTPUT ${_fuzzer}
    COMMAND ${HIL_CLANGXX} -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
            -I${CMAKE_SOURCE_DIR} ${_fuzz_sources} -o ${_fuzzer}
    DEPENDS ${_fuzz_sources} ${CMAKE_SOURCE_DIR}/actuator_gw/can_codec.hpp ${CMAKE_SOURCE_DIR}/actuator_gw/can_frame.hpp
            ${CMAKE_SOURCE_DIR}/actuator_gw/device_state_machine.hpp
    COMMENT "libFuzzer target can_codec_fuzzer (clang++)")
  add_custom_target(can_codec_fuzzer ALL DEPENDS ${_fuzzer})
  # New inputs go to a scratch directory; the committed corpus is only read.
  add_test(NAME can_codec_fuzz_test
    COMMAND sh -c "mkdir -p \"$1\" && exec \"$2\" -max_total_time=$3 -timeout=5 -print_final_stats=1 \"$1\" \"$4\""
            sh ${CMAKE_BINARY_DIR}/fuzz/can_codec ${_fuzzer} ${HIL_FUZZ_SECONDS} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
  set_tests_properties(can_codec_fuzz_test PROPERTIES TIMEOUT 300 LABELS fuzz)
endif()

hil_add_test(cylinder_node_test SOURCES cylinder_node_test.cpp DEPS hil_cylinder)
hil_add_test(gateway_test SOURCES gateway_test.cpp DEPS hil_gateway hil_cylinder)

# vcan HIL tests: the real processes on a real vcan, through deploy/vcan-run (native vcan or user-mode-linux).
hil_add_executable(vcan_hil_test SOURCES vcan_hil_test.cpp
  DEPS hil_gateway hil_can_transport hil_dds GTest::gtest GTest::gtest_main)
add_dependencies(vcan_hil_test actuator_gw cylinder_sim)
add_test(NAME vcan_hil_test COMMAND ${CMAKE_SOURCE_DIR}/deploy/vcan-run $<TARGET_FILE:vcan_hil_test>
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(vcan_hil_test PROPERTIES TIMEOUT 600 LABELS "vcan;hil"
  ENVIRONMENT "HIL_SOURCE_DIR=${CMAKE_SOURCE_DIR};HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
