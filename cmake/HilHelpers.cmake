# Project conventions, one place:
#   hil_add_library(NAME SOURCES ... DEPS ...)   a component library, includes from the project root
#   hil_add_executable(NAME SOURCES ... DEPS ...) a process or tool, lands in build/bin
#   hil_add_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s])  a GoogleTest executable registered with ctest
#   hil_add_bench(NAME SOURCES ... DEPS ...)     build/bin/bench_<component>, not run by ctest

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

# hil_add_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s] [UNIT] [TSAN])
#   UNIT marks a test of pure logic (no processes, no DDS, no CAN): it gets the label `unit` and joins the
#   target hil_unit_tests, which the sanitizer stage of `deploy/hil test` builds and runs under ASan+UBSan.
#   TSAN marks a test of threaded code (label `tsan`, target hil_tsan_tests): `deploy/hil tsan` builds and
#   runs these under ThreadSanitizer. A test that starts the project's processes lists them with
#   add_dependencies, so that the TSan build builds them too.
function(hil_add_test name)
  cmake_parse_arguments(ARG "UNIT;TSAN" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  hil_add_executable(${name} SOURCES ${ARG_SOURCES} DEPS ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  add_test(NAME ${name} COMMAND ${name} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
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

function(hil_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  hil_add_executable(${name} SOURCES ${ARG_SOURCES} DEPS ${ARG_DEPS})
endfunction()

# hil_add_fuzz(NAME ENTRY file.cpp LIBS ... CLANG_SOURCES ... [CLANG_FLAGS ...] [CLANG_LIBS -l...] CORPUS dir [SECONDS s])
#   NAME_replay_test: the corpus replayed through the entry point with the normal compiler (always, in ctest);
#   NAME_fuzzer + ctest NAME_fuzz_test (label fuzz): libFuzzer with ASan+UBSan for SECONDS, when clang++ is
#   installed (Debian clang + libclang-rt-14-dev). CLANG_SOURCES are the library sources the clang build
#   compiles itself (the project's libraries are built by g++). New inputs go to build/fuzz/NAME; the
#   committed corpus is only read.
set(HIL_FUZZ_SECONDS 20 CACHE STRING "Seconds each libFuzzer ctest runs")
set(HIL_FUZZ_SEED 1 CACHE STRING "libFuzzer seed of the ctest fuzz runs (fixed, so that a CI run is repeatable)")
find_program(HIL_CLANGXX NAMES clang++ clang++-14)
function(hil_add_fuzz name)
  cmake_parse_arguments(ARG "" "ENTRY;CORPUS;SECONDS" "LIBS;CLANG_SOURCES;CLANG_FLAGS;CLANG_LIBS" ${ARGN})
  if(NOT ARG_SECONDS)
    set(ARG_SECONDS ${HIL_FUZZ_SECONDS})
  endif()
  hil_add_executable(${name}_replay_test SOURCES ${ARG_ENTRY} ${CMAKE_SOURCE_DIR}/tests/support/fuzz_replay_main.cpp
    DEPS ${ARG_LIBS})
  add_test(NAME ${name}_replay_test COMMAND ${name}_replay_test ${ARG_CORPUS})
  set_tests_properties(${name}_replay_test PROPERTIES TIMEOUT 120 LABELS "fuzz-replay;unit")
  set_property(GLOBAL APPEND PROPERTY HIL_UNIT_TESTS ${name}_replay_test)
  if(HIL_CLANGXX)
    set(_fuzzer ${CMAKE_BINARY_DIR}/bin/${name}_fuzzer)
    add_custom_command(OUTPUT ${_fuzzer}
      COMMAND ${HIL_CLANGXX} -std=c++20 -O1 -g1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
              -I${CMAKE_SOURCE_DIR} ${ARG_CLANG_FLAGS} ${ARG_ENTRY} ${ARG_CLANG_SOURCES} ${ARG_CLANG_LIBS} -o ${_fuzzer}
      DEPENDS ${ARG_ENTRY} ${ARG_CLANG_SOURCES}
      COMMENT "libFuzzer target ${name}_fuzzer (clang++)")
    add_custom_target(${name}_fuzzer ALL DEPENDS ${_fuzzer})
    add_dependencies(${name}_fuzzer ${ARG_LIBS})  # generated sources (fastddsgen) exist before clang reads them
    add_test(NAME ${name}_fuzz_test
      COMMAND sh -c "mkdir -p \"$1\" && exec \"$2\" -seed=$5 -max_total_time=$3 -timeout=5 -rss_limit_mb=2048 -print_final_stats=1 \"$1\" \"$4\""
              sh ${CMAKE_BINARY_DIR}/fuzz/${name} ${_fuzzer} ${ARG_SECONDS} ${ARG_CORPUS} ${HIL_FUZZ_SEED})
    set_tests_properties(${name}_fuzz_test PROPERTIES TIMEOUT 300 LABELS fuzz)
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
