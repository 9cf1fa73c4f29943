#pragma once
// HealthEvent codes published on system/health by actuator_gw and cylinder_sim (source "actuator_gw",
// "cylinder_sim"), and the report they travel in inside the gateway's pure logic.
#include <cstdint>
#include <string>
#include <vector>

#include "idl/registry.hpp"

namespace hil::can {

enum class HealthSeverity : uint8_t { kInfo, kWarning, kError, kFatal };  // = hil::msg::Severity order

// The codes themselves are in the registry (idl/registry.hpp, listed in docs/registry.md):
// hil::can::health::kBusLoad is hil::codes::actuator_gw::kBusLoad.
namespace health {
using namespace hil::codes::actuator_gw;
}  // namespace health

struct HealthReport {
  HealthSeverity severity = HealthSeverity::kInfo;
  uint32_t code = 0;
  std::string text;
  std::vector<std::string> actuators{};  // the cylinders it is about (HealthEvent::actuators), building-file names
};

// Cylinders gathered for one aggregated event: "A01 (node 1 on vcan0), A02 (...)" and the bare names.
struct CylinderList {
  std::string text;
  std::vector<std::string> names;
  void add(const std::string& name, const std::string& detail = "") {
    text += (text.empty() ? "" : ", ") + name + (detail.empty() ? "" : " (" + detail + ")");
    names.push_back(name);
  }
  bool empty() const { return names.empty(); }
  void clear() { text.clear(); names.clear(); }
};

}  // namespace hil::can
