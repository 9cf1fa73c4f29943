#include "actuator_gw/can_process.hpp"

namespace hil::can {

CLI::Option* add_building_option(CLI::App& app, std::string& path) {
  return app.add_option("--building,--config", path, "building file or cylinder file (--config: the old name)")
      ->required();
}

}  // namespace hil::can
