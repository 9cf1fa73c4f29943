#include "idl/health.hpp"

#include <spdlog/spdlog.h>

namespace hil::dds {

hil::msg::HealthEvent health_event(uint64_t stamp_ns, const std::string& source, hil::msg::Severity severity,
                                   uint32_t code, const std::string& text, const std::vector<std::string>& actuators) {
  hil::msg::HealthEvent e;
  e.stamp_ns(stamp_ns);
  e.source(source);
  e.severity(severity);
  e.code(code);
  e.text(text);
  e.actuators(actuators);
  return e;
}

void log_health(const hil::msg::HealthEvent& e) {
  switch (e.severity()) {
    case hil::msg::SEVERITY_INFO: spdlog::info("{}: [{}] {}", e.source(), e.code(), e.text()); break;
    case hil::msg::SEVERITY_WARNING: spdlog::warn("{}: [{}] {}", e.source(), e.code(), e.text()); break;
    default: spdlog::error("{}: [{}] {}", e.source(), e.code(), e.text()); break;
  }
}

}  // namespace hil::dds
