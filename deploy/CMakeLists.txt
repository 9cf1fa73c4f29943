# deploy/: the recorder (also the launcher's DDS bridge); hil-launch is a Python script (deploy/launcher).
hil_add_library(hil_record SOURCES recorder/record_table.cpp DEPS PkgConfig::MATIO)
hil_add_executable(hil-recorder SOURCES recorder/recorder_main.cpp DEPS hil_record hil_dds CLI11::CLI11 spdlog::spdlog)
# build/bin/hil-launch: the launcher script, linked beside the executables it starts.
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/deploy/hil-launch ${CMAKE_BINARY_DIR}/bin/hil-launch SYMBOLIC)
add_subdirectory(rogue)
