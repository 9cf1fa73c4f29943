hil_add_executable(dds_echo_peer SOURCES dds_echo_peer.cpp DEPS hil_dds)
hil_add_test(dds_roundtrip_test SOURCES dds_roundtrip_test.cpp DEPS hil_dds LABELS dds TIMEOUT 120)
add_dependencies(dds_roundtrip_test dds_echo_peer)
hil_add_test(dds_layer_test SOURCES dds_layer_test.cpp DEPS hil_dds LABELS dds TIMEOUT 60)
