# tests of mpc (see tests/CMakeLists.txt for the convention)
hil_add_test(ocp_test SOURCES ocp_test.cpp DEPS hil_mpc_ocp)
