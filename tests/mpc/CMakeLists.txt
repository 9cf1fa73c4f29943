# tests of mpc (see tests/CMakeLists.txt for the convention)
hil_add_test(ocp_test SOURCES ocp_test.cpp DEPS hil_mpc_ocp LABELS mpc)
hil_add_test(ipopt_reference_test SOURCES ipopt_reference_test.cpp DEPS hil_mpc_ocp LABELS mpc)
hil_add_test(paper_study_test SOURCES paper_study_test.cpp DEPS hil_mpc_ocp LABELS mpc)
