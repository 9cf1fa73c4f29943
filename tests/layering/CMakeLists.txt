# Include layering (include_layering_test.py): a component's code includes only the components its CMake
# targets link, and the links follow the declared layers (idl <- model <- plant_sim, estimator, mpc,
# actuator_gw <- deploy); tests/ may include everything. Reads the target graph that cmake/HilHelpers.cmake
# writes at configure time (build/share/hil/targets.json); the checker's own self-test runs first.
add_test(NAME include_layering_test
  COMMAND sh -c "/usr/bin/python3 \"$1\" --self-test && exec /usr/bin/python3 \"$1\" \"$2\""
          sh ${CMAKE_CURRENT_SOURCE_DIR}/include_layering_test.py ${CMAKE_BINARY_DIR}/share/hil/targets.json)
set_tests_properties(include_layering_test PROPERTIES LABELS "layering" TIMEOUT 60)
