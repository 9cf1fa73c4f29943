# DDS Security (README "DDS Security"): authorised exchange, unsecured and unpermitted writers kept out.
hil_add_executable(sec_peer SOURCES sec_peer.cpp DEPS hil_dds)
hil_add_test(dds_security_test SOURCES dds_security_test.cpp DEPS hil_dds LABELS dds security TIMEOUT 120)
add_dependencies(dds_security_test sec_peer)
