# Topic types are generated from hil_types.idl by fastddsgen at build time (never committed).
set(HIL_IDL ${CMAKE_CURRENT_SOURCE_DIR}/hil_types.idl)
set(HIL_GEN_DIR ${CMAKE_BINARY_DIR}/idl)
set(HIL_GEN_SOURCES
  ${HIL_GEN_DIR}/hil_types.cxx
  ${HIL_GEN_DIR}/hil_typesPubSubTypes.cxx)
add_custom_command(
  OUTPUT ${HIL_GEN_SOURCES} ${HIL_GEN_DIR}/hil_types.h ${HIL_GEN_DIR}/hil_typesPubSubTypes.h
  COMMAND ${CMAKE_COMMAND} -E make_directory ${HIL_GEN_DIR}
  COMMAND ${FASTDDSGEN} -replace -d ${HIL_GEN_DIR} ${HIL_IDL} > ${HIL_GEN_DIR}/fastddsgen.log
  DEPENDS ${HIL_IDL}
  COMMENT "fastddsgen: generating topic types from hil_types.idl"
  VERBATIM)

# Generated code: compiled without the project's warning flags (it is not ours to fix).
add_library(hil_idl_types ${HIL_GEN_SOURCES})
target_include_directories(hil_idl_types PUBLIC ${CMAKE_BINARY_DIR})
target_link_libraries(hil_idl_types PUBLIC fastcdr fastrtps)

# A HealthEvent and its log line (idl/health.hpp).
hil_add_library(hil_health SOURCES health.cpp DEPS hil_idl_types spdlog::spdlog)

hil_add_library(hil_dds
  SOURCES dds.cpp
  DEPS hil_idl_types hil_health fastrtps fastcdr spdlog::spdlog Threads::Threads)

# SCHED_FIFO and mlockall for the loop's processes (--rt-priority).
hil_add_library(hil_realtime SOURCES realtime.cpp DEPS spdlog::spdlog)

# Validation of received samples (pure functions on the generated types; fuzzed in tests/fuzz).
hil_add_library(hil_sample_checks SOURCES sample_checks.cpp actuator_state_merge.cpp DEPS hil_idl_types)

# The log set-up of every process (idl/logging.hpp): stderr, SPDLOG_LEVEL.
hil_add_library(hil_logging SOURCES logging.cpp DEPS spdlog::spdlog)

# The start-up and end of every process (idl/process_startup.hpp): logging, signals, SCHED_FIFO, participant,
# health reporter, start-up waits, model/info (published and checked), the summary event and JSON line.
hil_add_library(hil_process_startup SOURCES process_startup.cpp
  DEPS hil_dds hil_logging hil_realtime hil_sample_checks CLI11::CLI11 spdlog::spdlog)

# idl's header-only parts (registry.hpp, actuator_status.hpp, cli_parse.hpp, command_expiry.hpp): a target to link, so that a
# component including them declares it (the include-layering check, tests/layering/include_layering_test.py).
add_library(hil_idl_headers INTERFACE)
target_include_directories(hil_idl_headers INTERFACE ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})

# The registry of health codes, exit codes and fault kinds (idl/registry.hpp), and hil-registry, which writes
# it as JSON into build/share/hil/registry.json (for the launcher and the report) at every build.
hil_add_library(hil_registry SOURCES registry_text.cpp DEPS nlohmann_json::nlohmann_json)
hil_add_executable(hil-registry SOURCES registry_main.cpp DEPS hil_registry CLI11::CLI11)
set(HIL_REGISTRY_JSON ${CMAKE_BINARY_DIR}/share/hil/registry.json)
add_custom_command(
  OUTPUT ${HIL_REGISTRY_JSON}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/share/hil
  COMMAND hil-registry --json --out ${HIL_REGISTRY_JSON}
  DEPENDS hil-registry
  COMMENT "hil-registry: writing share/hil/registry.json"
  VERBATIM)
add_custom_target(hil_registry_json ALL DEPENDS ${HIL_REGISTRY_JSON})
