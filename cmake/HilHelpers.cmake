# Project conventions, one place:
#   hil_add_library(NAME SOURCES ... DEPS ...)   a component library, includes from the project root
#   hil_add_executable(NAME SOURCES ... DEPS ...) a process or tool, lands in build/bin
#   hil_add_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s])  a GoogleTest executable registered with ctest
#   hil_add_bench(NAME SOURCES ... DEPS ... [IN_ALL])  build/bin/bench_<component>, not run by ctest (target hil_benches)

function(hil_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  target_compile_options(${name} PRIVATE ${HIL_WARNING_FLAGS})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS})
endfunction()

function(hil_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})
  target_compile_options(${name} PRIVATE ${HIL_WARNING_FLAGS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} hil_version)  # --version (idl/version.hpp)
endfunction()

# hil_add_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s] [UNIT] [TSAN] [ASAN_SKIP Suite.Case ...])
#   UNIT marks a test of pure logic (no processes, no DDS, no CAN): it gets the label `unit` and joins the
#   target hil_unit_tests, which the sanitizer stage of `deploy/hil test` builds and runs under ASan+UBSan.
#   TSAN marks a test of threaded code (label `tsan`, target hil_tsan_tests): `deploy/hil tsan` builds and
#   runs these under ThreadSanitizer. A test that starts the project's processes lists them with
#   add_dependencies, so that the TSan build builds them too.
#   ASAN_SKIP names test cases that the ASan build leaves out (gtest_filter): the long numerical reproductions,
#   whose code the test's other cases run under ASan as well; every build but the ASan one runs them.
function(hil_add_test name)
  cmake_parse_arguments(ARG "UNIT;TSAN" "TIMEOUT" "SOURCES;DEPS;LABELS;ASAN_SKIP" ${ARGN})
  hil_add_executable(${name} SOURCES ${ARG_SOURCES} DEPS ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  set(_args "")
  if(HIL_SANITIZE_ADDRESS AND ARG_ASAN_SKIP)
    list(JOIN ARG_ASAN_SKIP ":" _skip)
    set(_args "--gtest_filter=-${_skip}")
  endif()
  add_test(NAME ${name} COMMAND ${name} ${_args} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(${name} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
    ENVIRONMENT "HIL_SOURCE_DIR=${CMAKE_SOURCE_DIR};HIL_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
  if(ARG_UNIT)
    list(APPEND ARG_LABELS unit)
    set_property(GLOBAL APPEND PROPERTY HIL_UNIT_TESTS ${name})
  endif()
  if(ARG_TSAN)
    list(APPEND ARG_LABELS tsan)
    set_property(GLOBAL APPEND PROPERTY HIL_TSAN_TESTS ${name})
  endif()
  if(ARG_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${ARG_LABELS}")
  endif()
endfunction()

# hil_add_bench(NAME SOURCES ... DEPS ... [IN_ALL]): a benchmark joins the target hil_benches, not the default
#   target: `deploy/hil build` builds both, `deploy/hil test` builds the default one for ctest and the benchmarks
#   beside it (docs/testing.md, "Where CI time goes"). IN_ALL: a benchmark that scenarios run (bench_timer,
#   the machine's timer floor) is in the default target too.
function(hil_add_bench name)
  cmake_parse_arguments(ARG "IN_ALL" "" "SOURCES;DEPS" ${ARGN})
  hil_add_executable(${name} SOURCES ${ARG_SOURCES} DEPS ${ARG_DEPS})
  if(NOT ARG_IN_ALL)
    set_target_properties(${name} PROPERTIES EXCLUDE_FROM_ALL TRUE)
  endif()
  set_property(GLOBAL APPEND PROPERTY HIL_BENCHES ${name})
endfunction()

# hil_vcan_test(NAME): a test that boots the user-mode guest (deploy/vcan-run) holds the ctest resource lock
#   uml_vcan (one guest at a time), and starts before the other tests: that chain is most of ctest's wall time at
#   -j 2, so it must not wait behind short tests. ctest starts the highest COST first when it has no timing
#   history (a clean checkout, CI); later runs order by the measured times, which gives the same order.
function(hil_vcan_test name)
  set_tests_properties(${name} PROPERTIES RESOURCE_LOCK uml_vcan COST 1000)
endfunction()

# hil_add_fuzz(NAME ENTRY file.cpp LIBS ... CORPUS dir [SECONDS s])
#   NAME_replay_test (labels fuzz-replay, unit): the corpus replayed through the entry point, in every build.
#   NAME_fuzzer + ctest NAME_fuzz_test (labels fuzz, libfuzzer): libFuzzer for SECONDS, built only in the sanitizer build
#   when its compiler is clang (`deploy/hil sanitize` configures build-asan/ with clang++): the entry point is
#   linked with -fsanitize=fuzzer against the project's libraries LIBS as that build compiles them (ASan+UBSan),
#   with coverage instrumentation (-fsanitize=fuzzer-no-link) added to LIBS so that libFuzzer sees their
#   branches. Target hil_fuzzers builds them all. New inputs go to <build>/fuzz/NAME; the committed corpus is
#   only read.
set(HIL_FUZZ_SECONDS 20 CACHE STRING "Seconds each libFuzzer ctest runs")
set(HIL_FUZZ_SEED 1 CACHE STRING "libFuzzer seed of the ctest fuzz runs (fixed, so that a CI run is repeatable)")
if(HIL_SANITIZE_ADDRESS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  set(HIL_FUZZERS ON)
else()
  set(HIL_FUZZERS OFF)
endif()
function(hil_add_fuzz name)
  cmake_parse_arguments(ARG "" "ENTRY;CORPUS;SECONDS" "LIBS" ${ARGN})
  if(NOT ARG_SECONDS)
    set(ARG_SECONDS ${HIL_FUZZ_SECONDS})
  endif()
  hil_add_executable(${name}_replay_test SOURCES ${ARG_ENTRY} ${CMAKE_SOURCE_DIR}/tests/support/fuzz_replay_main.cpp
    DEPS ${ARG_LIBS})
  add_test(NAME ${name}_replay_test COMMAND ${name}_replay_test ${ARG_CORPUS})
  set_tests_properties(${name}_replay_test PROPERTIES TIMEOUT 120 LABELS "fuzz-replay;unit")
  set_property(GLOBAL APPEND PROPERTY HIL_UNIT_TESTS ${name}_replay_test)
  if(HIL_FUZZERS)
    add_executable(${name}_fuzzer ${ARG_ENTRY})
    target_include_directories(${name}_fuzzer PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})
    target_compile_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
    target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
    target_link_libraries(${name}_fuzzer PRIVATE ${ARG_LIBS})
    foreach(lib ${ARG_LIBS})
      target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link)
    endforeach()
    set_property(GLOBAL APPEND PROPERTY HIL_FUZZERS ${name}_fuzzer)
    add_test(NAME ${name}_fuzz_test
      COMMAND sh -c "mkdir -p \"$1\" && exec \"$2\" -seed=$5 -max_total_time=$3 -timeout=5 -rss_limit_mb=2048 -print_final_stats=1 \"$1\" \"$4\""
              sh ${CMAKE_BINARY_DIR}/fuzz/${name} $<TARGET_FILE:${name}_fuzzer> ${ARG_SECONDS} ${ARG_CORPUS} ${HIL_FUZZ_SEED})
    set_tests_properties(${name}_fuzz_test PROPERTIES TIMEOUT 300 LABELS "fuzz;libfuzzer")
  endif()
endfunction()

# The build's target graph as CMake knows it, for the include-layering check (tests/layering/): at the end of
# the configure step, every target of the tree with its source directory, sources and direct link libraries,
# written to build/share/hil/targets.json. Nothing else reads it.
function(_hil_collect_targets dir out_var)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub ${subdirs})
    _hil_collect_targets(${sub} sub_targets)
    list(APPEND targets ${sub_targets})
  endforeach()
  set(${out_var} ${targets} PARENT_SCOPE)
endfunction()

function(_hil_json_list out_var)
  set(items "")
  foreach(v ${ARGN})
    if(v MATCHES "^\\$<")  # generator expressions are not targets of the tree
      continue()
    endif()
    string(REPLACE "\\" "\\\\" v "${v}")
    string(REPLACE "\"" "\\\"" v "${v}")
    list(APPEND items "\"${v}\"")
  endforeach()
  list(JOIN items ", " joined)
  set(${out_var} "[${joined}]" PARENT_SCOPE)
endfunction()

function(hil_write_target_graph)
  _hil_collect_targets(${CMAKE_SOURCE_DIR} targets)
  set(entries "")
  foreach(t ${targets})
    get_target_property(type ${t} TYPE)
    if(type STREQUAL "UTILITY")
      continue()
    endif()
    get_target_property(src_dir ${t} SOURCE_DIR)
    get_target_property(sources ${t} SOURCES)
    if(type STREQUAL "INTERFACE_LIBRARY" OR NOT sources)
      set(sources "")
    endif()
    get_target_property(links ${t} LINK_LIBRARIES)
    get_target_property(ilinks ${t} INTERFACE_LINK_LIBRARIES)
    if(NOT links)
      set(links "")
    endif()
    if(NOT ilinks)
      set(ilinks "")
    endif()
    _hil_json_list(j_sources ${sources})
    _hil_json_list(j_links ${links} ${ilinks})
    list(APPEND entries "    \"${t}\": {\"type\": \"${type}\", \"source_dir\": \"${src_dir}\", \"sources\": ${j_sources}, \"links\": ${j_links}}")
  endforeach()
  list(JOIN entries ",\n" body)
  file(WRITE ${CMAKE_BINARY_DIR}/share/hil/targets.json
       "{\n  \"source_root\": \"${CMAKE_SOURCE_DIR}\",\n  \"binary_root\": \"${CMAKE_BINARY_DIR}\",\n  \"targets\": {\n${body}\n  }\n}\n")
endfunction()
cmake_language(DEFER DIRECTORY ${CMAKE_SOURCE_DIR} CALL hil_write_target_graph)
