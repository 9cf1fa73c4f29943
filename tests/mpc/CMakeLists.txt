# tests of mpc (see tests/CMakeLists.txt for the convention)
hil_add_test(ocp_test SOURCES ocp_test.cpp DEPS hil_mpc_ocp LABELS mpc UNIT)
# ASAN_SKIP (cmake/HilHelpers.cmake): the ASan build leaves out the long numerical reproductions (the paper tower
# through Ipopt, the top-storey study, the singular-arc convergence on N = 100..400 and on the 12-actuator frame:
# 30-55 s each under ASan); the same solvers run under ASan through these tests' other cases and ocp_test,
# turnpike_test, and every other build runs them whole.
hil_add_test(ipopt_reference_test SOURCES ipopt_reference_test.cpp DEPS hil_mpc_ipopt hil_mpc_study LABELS mpc UNIT
  ASAN_SKIP IpoptReference.MatchesTheFastSolverOnThePaperTowerShortHorizon)
hil_add_test(paper_study_test SOURCES paper_study_test.cpp DEPS hil_mpc_study LABELS mpc UNIT
  ASAN_SKIP PaperStudy.TopStoreyWeightPhWithdrawsMostAndQuadraticIsNotMonotone)
hil_add_test(mpc_controller_test SOURCES mpc_controller_test.cpp DEPS hil_mpc_controller LABELS mpc UNIT)
# Smooth inputs (docs/mpc.md): the input-rate term, the difference form of the supplied energy, the command filter.
hil_add_test(smooth_inputs_test SOURCES smooth_inputs_test.cpp DEPS hil_mpc_controller LABELS mpc UNIT)
# Persistent loads (docs/mpc.md): the prediction with a constant load, its references, the load observer.
hil_add_test(load_prediction_test SOURCES load_prediction_test.cpp DEPS hil_mpc_controller LABELS mpc UNIT)
hil_add_test(mpc_loop_test SOURCES mpc_loop_test.cpp DEPS hil_mpc_loop LABELS mpc UNIT)
hil_add_test(mpc_options_test SOURCES mpc_options_test.cpp DEPS hil_mpc_options LABELS mpc UNIT)
hil_add_test(mpc_process_test SOURCES mpc_process_test.cpp DEPS hil_dds hil_model LABELS mpc dds TIMEOUT 300)
add_dependencies(mpc_process_test mpc)
hil_add_test(turnpike_test SOURCES turnpike_test.cpp DEPS hil_mpc_ocp LABELS mpc UNIT)
hil_add_test(singular_arc_test SOURCES singular_arc_test.cpp DEPS hil_mpc_ocp LABELS mpc UNIT
  ASAN_SKIP SingularArc.WithoutStateWeightTheFormulaHoldsToSecondOrder SingularArc.DiscreteIdentityOnTheSyntheticFrame)
