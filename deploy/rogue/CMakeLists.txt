# hil-rogue: a rogue publisher of bad samples for the fault scenarios (deploy/scenarios/faults/rogue-*.toml).
hil_add_executable(hil-rogue SOURCES rogue_main.cpp
  DEPS hil_dds hil_sample_checks hil_idl_headers nlohmann_json::nlohmann_json CLI11::CLI11 spdlog::spdlog)
