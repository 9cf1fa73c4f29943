#pragma once
// One HealthEvent (system/health, actuators/health), and its log line: "SOURCE: [CODE] TEXT", warning and
// above as warnings/errors, info as info. Every publisher of health events builds and logs them with these
// (hil::dds::HealthReporter, plant_sim's loop, actuator_gw, cylinder_sim), so the record and the logs agree.
// No DDS entities: the plant's loop library uses it without a participant.
#include <cstdint>
#include <string>
#include <vector>

#include "idl/hil_types.h"

namespace hil::dds {

hil::msg::HealthEvent health_event(uint64_t stamp_ns, const std::string& source, hil::msg::Severity severity,
                                   uint32_t code, const std::string& text,
                                   const std::vector<std::string>& actuators = {});
void log_health(const hil::msg::HealthEvent& event);

}  // namespace hil::dds
