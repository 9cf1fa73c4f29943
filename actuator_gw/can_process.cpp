#include "actuator_gw/can_process.hpp"

#include <exception>

#include "idl/registry.hpp"

namespace hil::can {

CLI::Option* add_building_option(CLI::App& app, std::string& path) {
  return app.add_option("--building,--config", path, "building file or cylinder file (--config: the old name)")
      ->required();
}

CanConfig load_can_config_input(const std::string& path) {
  try {
    return load_can_config(path);
  } catch (const hil::InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw hil::InputError(e.what());
  }
}

}  // namespace hil::can
