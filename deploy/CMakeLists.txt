# deploy/: the recorder (also the launcher's DDS bridge); hil-launch is a Python script (deploy/launcher).
# The record is HDF5 (libhdf5-dev, serial), written as the run goes (deploy/recorder/record_file.hpp).
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5-serial)
hil_add_library(hil_record SOURCES recorder/record_file.cpp DEPS PkgConfig::HDF5 spdlog::spdlog)
# hil-recorder's logic (reader thread, bounded queue, rows, commands): a library, unit-tested (recorder_core_test).
hil_add_library(hil_recorder_core SOURCES recorder/recorder_core.cpp DEPS hil_record hil_dds hil_model spdlog::spdlog)
hil_add_executable(hil-recorder SOURCES recorder/recorder_main.cpp
  DEPS hil_recorder_core hil_record hil_dds hil_process_startup hil_logging hil_model CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
# bench_recorder: hil-recorder's memory at the soak's rates, fed by a synthetic publisher (docs/recorder.md).
hil_add_bench(bench_recorder SOURCES recorder/bench_recorder.cpp DEPS hil_record hil_dds CLI11::CLI11 nlohmann_json::nlohmann_json)
add_dependencies(bench_recorder hil-recorder)
# The versions of the libraries this build was configured with, for the record's root attribute
# "package_versions" (every process of a run is built in the same tree against the same ones).
set(_hil_versions "")
foreach(_pkg fastrtps fastcdr Eigen3 Ceres SUNDIALS CLI11 nlohmann_json spdlog tomlplusplus IPOPT MATIO HDF5)
  if(DEFINED ${_pkg}_VERSION AND NOT "${${_pkg}_VERSION}" STREQUAL "")
    string(APPEND _hil_versions "${_pkg} ${${_pkg}_VERSION}, ")
  endif()
endforeach()
string(REGEX REPLACE ", $" "" _hil_versions "${_hil_versions}")
target_compile_definitions(hil-recorder PRIVATE "HIL_PACKAGE_VERSIONS=\"${_hil_versions}\"")
# build/bin/hil-launch: the launcher script, linked beside the executables it starts.
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/deploy/hil-launch ${CMAKE_BINARY_DIR}/bin/hil-launch SYMBOLIC)
add_subdirectory(rogue)
add_subdirectory(scaling)
