#pragma once
// What the mains of actuator_gw and cylinder_sim share (library hil_can_process; docs/actuator_gw.md):
// the building option (the configuration's load is hil::can::load_can_config, whose errors are input errors).
//
//   std::string building;
//   hil::can::add_building_option(app, building);          // --building FILE (alias --config FILE)
//   ... hil::dds::run_process("actuator_gw", [&] {
//     const hil::can::CanConfig config = hil::can::load_can_config(building);  // bad file: exit 2
#include <string>

#include <CLI/CLI.hpp>

#include "actuator_gw/can_config.hpp"

namespace hil::can {

// --building FILE, required: a building file or a cylinder file (actuator_gw/can_config.hpp). --config is
// the same option under its old name (the launcher and older scenarios pass it).
CLI::Option* add_building_option(CLI::App& app, std::string& path);

}  // namespace hil::can
