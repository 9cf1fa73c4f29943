# HIL testbench for energy-optimal vibration control of adaptive structures.
# One library per component plus thin executables; binaries land in build/bin.
cmake_minimum_required(VERSION 3.25)
project(hil_adaptive_structures VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(HIL_WERROR "Treat warnings as errors" OFF)
option(HIL_SANITIZE_ADDRESS "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HIL_SANITIZE_THREAD "Build with ThreadSanitizer" OFF)

# Warnings apply to the project's own code only (generated DDS code is compiled with its own flags).
set(HIL_WARNING_FLAGS -Wall -Wextra)
if(HIL_WERROR)
  list(APPEND HIL_WARNING_FLAGS -Werror)
endif()
if(HIL_SANITIZE_ADDRESS)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_compile_definitions(HIL_ASAN_BUILD)  # for code that must know (g++ and clang++ spell the macro differently)
  add_link_options(-fsanitize=address,undefined)
endif()
if(HIL_SANITIZE_THREAD)
  add_compile_options(-fsanitize=thread)
  add_link_options(-fsanitize=thread)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(HilDependencies)
include(HilHelpers)

enable_testing()

# The version and the commit every executable answers --version with (idl/version.hpp): regenerated at every
# build, rewritten only when the commit changed.
set(HIL_VERSION_CPP ${CMAKE_BINARY_DIR}/generated/hil_version.cpp)
set(HIL_VERSION_ARGS -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DVERSION=${PROJECT_VERSION} -DOUT=${HIL_VERSION_CPP}
    -P ${CMAKE_SOURCE_DIR}/cmake/HilVersion.cmake)
execute_process(COMMAND ${CMAKE_COMMAND} ${HIL_VERSION_ARGS})
add_custom_target(hil_version_source COMMAND ${CMAKE_COMMAND} ${HIL_VERSION_ARGS} BYPRODUCTS ${HIL_VERSION_CPP}
  COMMENT "version ${PROJECT_VERSION} and the commit")
add_library(hil_version STATIC ${HIL_VERSION_CPP})
add_dependencies(hil_version hil_version_source)
target_include_directories(hil_version PRIVATE ${CMAKE_SOURCE_DIR})

add_subdirectory(idl)
add_subdirectory(model)
add_subdirectory(plant_sim)
add_subdirectory(estimator)
add_subdirectory(mpc)
add_subdirectory(actuator_gw)
add_subdirectory(deploy)
add_subdirectory(tests)

# Every test marked UNIT (cmake/HilHelpers.cmake): the sanitizer stage builds only these.
get_property(HIL_UNIT_TEST_TARGETS GLOBAL PROPERTY HIL_UNIT_TESTS)
add_custom_target(hil_unit_tests DEPENDS ${HIL_UNIT_TEST_TARGETS})
# Every libFuzzer target (hil_add_fuzz; only in a sanitizer build by clang): the sanitizer stage builds these too.
get_property(HIL_FUZZER_TARGETS GLOBAL PROPERTY HIL_FUZZERS)
add_custom_target(hil_fuzzers DEPENDS ${HIL_FUZZER_TARGETS})
# Every benchmark (hil_add_bench): `deploy/hil build` builds them beside the default target.
get_property(HIL_BENCH_TARGETS GLOBAL PROPERTY HIL_BENCHES)
add_custom_target(hil_benches DEPENDS ${HIL_BENCH_TARGETS})
# Every test marked TSAN: the ThreadSanitizer stage (deploy/hil tsan) builds only these (and their processes).
get_property(HIL_TSAN_TEST_TARGETS GLOBAL PROPERTY HIL_TSAN_TESTS)
add_custom_target(hil_tsan_tests DEPENDS ${HIL_TSAN_TEST_TARGETS})
