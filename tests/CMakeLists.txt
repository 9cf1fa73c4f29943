# One convention for the whole tree: tests/<component>/<file>_test.cpp, one GoogleTest executable per file,
# registered with ctest by hil_add_test; multi-process tests start the real executables from build/bin.
add_subdirectory(idl)
add_subdirectory(model)
add_subdirectory(plant_sim)
add_subdirectory(estimator)
add_subdirectory(mpc)
add_subdirectory(actuator_gw)
add_subdirectory(deploy)
add_subdirectory(integration)
add_subdirectory(fuzz)
add_subdirectory(security)
add_subdirectory(scenarios)
add_subdirectory(layering)

# The ThreadSanitizer stage's control (deploy/hil tsan): a deliberate race must be reported with the stage's
# own suppressions, else the stage could pass while seeing nothing.
if(HIL_SANITIZE_THREAD)
  hil_add_executable(tsan_race_probe SOURCES support/tsan_race_probe.cpp DEPS Threads::Threads)
  add_test(NAME tsan_probe_test
    COMMAND sh -c "TSAN_OPTIONS=suppressions=$1 \"$2\" 2>&1 | grep -q 'WARNING: ThreadSanitizer: data race'"
            sh ${CMAKE_SOURCE_DIR}/tests/tsan.supp $<TARGET_FILE:tsan_race_probe>)
  set_tests_properties(tsan_probe_test PROPERTIES LABELS tsan TIMEOUT 60)
  set_property(GLOBAL APPEND PROPERTY HIL_TSAN_TESTS tsan_race_probe)
endif()
