# DDS Security (docs/security.md): authorised exchange, unsecured and unpermitted writers kept out.
hil_add_executable(sec_peer SOURCES sec_peer.cpp DEPS hil_dds)
hil_add_test(dds_security_test SOURCES dds_security_test.cpp DEPS hil_dds LABELS dds security TIMEOUT 120)
add_dependencies(dds_security_test sec_peer)
# DDS Security down to the bus: secure actuator_gw + cylinder_sim on vcan (through deploy/vcan-run); candump
# shows no frame of an unauthenticated or unpermitted mpc/command writer, and both attempts are reported.
hil_add_executable(secure_can_test SOURCES secure_can_test.cpp
  DEPS hil_gateway hil_can_transport hil_dds GTest::gtest GTest::gtest_main)
add_dependencies(secure_can_test actuator_gw cylinder_sim sec_peer)
add_test(NAME secure_can_test COMMAND ${CMAKE_SOURCE_DIR}/deploy/vcan-run $<TARGET_FILE:secure_can_test>
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(secure_can_test PROPERTIES TIMEOUT 900 LABELS "vcan;hil;security"
  ENVIRONMENT "HIL_SOURCE_DIR=${CMAKE_SOURCE_DIR};HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
hil_vcan_test(secure_can_test)
