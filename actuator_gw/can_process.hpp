#pragma once
// What the mains of actuator_gw and cylinder_sim share (library hil_can_process; docs/actuator_gw.md):
// the building option and the load of the CAN configuration, one way for both.
//
//   std::string building;
//   hil::can::add_building_option(app, building);          // --building FILE (alias --config FILE)
//   ... hil::dds::run_process("actuator_gw", [&] {
//     const hil::can::CanConfig config = hil::can::load_can_config_input(building);  // bad file: exit 2
#include <string>

#include <CLI/CLI.hpp>

#include "actuator_gw/can_config.hpp"

namespace hil::can {

// --building FILE, required: a building file or a cylinder file (actuator_gw/can_config.hpp). --config is
// the same option under its old name (the launcher and older scenarios pass it).
CLI::Option* add_building_option(CLI::App& app, std::string& path);

// load_can_config(path); any error is rethrown as hil::InputError (idl/registry.hpp), with the file and the
// entry, so that hil::dds::run_process exits with 2 (usage) before anything starts. Both tested in
// tests/actuator_gw/can_process_test.cpp.
CanConfig load_can_config_input(const std::string& path);

}  // namespace hil::can
