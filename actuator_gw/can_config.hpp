#pragma once
// Which cylinders sit on which CAN bus: the configuration shared by actuator_gw and cylinder_sim.
//
// Two file formats are accepted by load_can_config():
//   1. A building file (deploy/buildings/*.toml): its `actuator` entries give name, force_max_N,
//      can_interface and can_node_id, in the order of the model's inputs (ActuatorCommand.force_N[i]).
//      The dynamics take the defaults of CylinderDynamicsParams.
//   2. A cylinder file of its own:
//        control_period_s = 0.01          # optional, time per SYNC
//        heartbeat_period_s = 0.1         # optional, node heartbeat producer period
//        bitrate_bps = 1000000            # optional, for the bus load figure
//        cylinder = [
//          { name = "A01", interface = "vcan0", node_id = 1, force_max_N = 100000.0,
//            time_constant_s = 0.005, rate_limit_N_per_s = 2e7 },   # the last two optional
//        ]
// Swapping simulated for real cylinders changes only interface names and node ids here. Every error names
// the file, the entry and what to fix (missing key, node id outside 1..127, duplicate (interface, node id),
// non-positive limit).
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/cylinder_dynamics.hpp"
#include "idl/registry.hpp"

namespace hil::can {

// What load_can_config throws for a bad file (missing, unreadable, wrong keys or values): an input error, so
// that a main's hil::dds::run_process exits with 2 (usage) before anything starts.
class CanConfigError : public hil::InputError {
 public:
  using hil::InputError::InputError;
};

struct CylinderSpec {
  std::string name;
  std::string interface;
  int node_id = 0;
  CylinderDynamicsParams dynamics;  // dynamics.force_max_N is the cylinder's force limit
};

struct CanConfig {
  static constexpr double kDefaultControlPeriod_s = 0.01;
  static constexpr double kDefaultHeartbeatPeriod_s = 0.1;
  static constexpr double kDefaultBitrate_bps = 1.0e6;

  std::string source;  // the file it came from
  std::vector<CylinderSpec> cylinders;
  std::optional<double> control_period_s;  // unset: the process's option or kDefaultControlPeriod_s
  double heartbeat_period_s = kDefaultHeartbeatPeriod_s;
  double bitrate_bps = kDefaultBitrate_bps;

  // The distinct interfaces in order of first use.
  std::vector<std::string> interfaces() const;
  // Empty when valid; else every problem found, one per line.
  std::string validate() const;
};

// Reads either format (see above); throws std::runtime_error with file and entry on any problem.
CanConfig load_can_config(const std::string& path);  // CanConfigError (or a BuildingError) for a bad file
CanConfig parse_can_config_string(const std::string& toml_text, const std::string& origin = "<string>");

}  // namespace hil::can
