# Scenario tests: each scenario of deploy/scenarios/faults runs through hil-launch (real processes, real DDS,
# lockstep and seeded) and passes when every [[assert]] of the scenario holds (hil-launch exits 0).
# hil_add_scenario_test(NAME SCENARIO [VCAN] [REALTIME] [TIMEOUT s]): VCAN scenarios run inside deploy/vcan-run and
# hold the ctest resource lock uml_vcan (one user-mode guest at a time); REALTIME scenarios (plant_sim --mode
# realtime, wall-clock bounds) run alone (RUN_SERIAL), so that no other test takes their cores. The record,
# logs and report stay in build/scenario-out/NAME (outside /tmp: the guest's /tmp is its own).
function(hil_add_scenario_test name scenario)
  cmake_parse_arguments(S "VCAN;REALTIME" "TIMEOUT" "" ${ARGN})
  if(NOT S_TIMEOUT)
    set(S_TIMEOUT 600)
  endif()
  set(out "${CMAKE_BINARY_DIR}/scenario-out/${name}")
  if(NOT IS_ABSOLUTE ${scenario})
    set(scenario ${PROJECT_SOURCE_DIR}/${scenario})
  endif()
  add_test(NAME scenario_${name}
    COMMAND ${CMAKE_COMMAND} -E env HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin
            ${PROJECT_SOURCE_DIR}/deploy/hil-launch ${scenario} --out ${out})
  set(labels scenario)
  if(S_VCAN)
    list(APPEND labels vcan hil)
    hil_vcan_test(scenario_${name})
  endif()
  if(S_REALTIME)
    list(APPEND labels realtime)
    set_tests_properties(scenario_${name} PROPERTIES RUN_SERIAL TRUE)
  endif()
  set_tests_properties(scenario_${name} PROPERTIES LABELS "${labels}" TIMEOUT ${S_TIMEOUT})
endfunction()

# Faults on the bus and the cylinders (CAN scenarios; deploy/scenarios/faults/can-*, cylinder-*, command-loss).
include(${CMAKE_CURRENT_SOURCE_DIR}/can_faults.cmake)
# Faults of sensors, processes and topics (deploy/scenarios/faults/sensor-*, estimator-*, mpc-*, rogue-*).
include(${CMAKE_CURRENT_SOURCE_DIR}/dds_faults.cmake)

# The lockstep CAN loop with the estimator (can-estimator.toml, the main job until the real-time loop took its
# place) with DDS Security on (docs/security.md, "The default scenario with security on"): the same file with
# `security = true` added to [scenario], written into the build tree at configure time.
set(default_scenario ${PROJECT_SOURCE_DIR}/deploy/scenarios/can-estimator.toml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${default_scenario})
file(READ ${default_scenario} text)
# Its wall-clock bound is 180 s instead of the main job's 900 (it takes 25 s): one CI run stalled here, the
# plant waiting out its 20 s lockstep timeout at every tick, and used up 915 s before it failed; ctest's one
# retry (deploy/hil test) then costs minutes, not a quarter of an hour.
string(REPLACE "[scenario]\n" "[scenario]\nsecurity = true\n" secure_text "${text}")
string(REGEX REPLACE "\ntimeout_s = [0-9]+\n" "\ntimeout_s = 180\n" secure_text "${secure_text}")
if(secure_text STREQUAL text OR NOT secure_text MATCHES "\ntimeout_s = 180\n")
  message(FATAL_ERROR "${default_scenario}: no [scenario] line to add security = true to, or no timeout_s line")
endif()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/can-estimator-secure.toml "${secure_text}")
hil_add_scenario_test(can_estimator_secure ${CMAKE_CURRENT_BINARY_DIR}/can-estimator-secure.toml VCAN TIMEOUT 300)

# The paper's comparison in closed loop (deploy/scenarios/paper-comparison.toml): pH cost against the quadratic
# cost with mu = 1e-6 and 1e-8, each a run of ideal-estimator.toml, beside hil-ocp's open-loop optima. Passes
# when every run passes and the pH closed loop withdraws the most and at least 80 % of the open-loop optimum.
add_test(NAME scenario_paper_comparison
  COMMAND ${CMAKE_COMMAND} -E env HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin
          ${PROJECT_SOURCE_DIR}/deploy/hil-compare ${PROJECT_SOURCE_DIR}/deploy/scenarios/paper-comparison.toml
          --out ${CMAKE_BINARY_DIR}/scenario-out/paper_comparison)
set_tests_properties(scenario_paper_comparison PROPERTIES LABELS "scenario;integration" TIMEOUT 1800)
# A bad comparison file is an error naming the file and the key (exit 2).
add_test(NAME scenario_bad_comparison_file
  COMMAND ${PROJECT_SOURCE_DIR}/deploy/hil-compare ${CMAKE_CURRENT_SOURCE_DIR}/data/bad-comparison.toml
          --out ${CMAKE_BINARY_DIR}/scenario-out/bad_comparison)
set_tests_properties(scenario_bad_comparison_file PROPERTIES LABELS "scenario" TIMEOUT 60
  PASS_REGULAR_EXPRESSION "bad-comparison.toml: case\\[0\\]\\.set: expected a list of \"VAR=VALUE\" strings")
