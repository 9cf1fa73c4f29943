#include "actuator_gw/cylinder_group.hpp"

#include <algorithm>

#include "idl/actuator_status.hpp"

namespace hil::can {

CylinderGroup::CylinderGroup(const CanConfig& building, const std::vector<std::string>& interfaces)
    : group_(building), interfaces_(interfaces), width_(building.cylinders.size()) {
  if (interfaces.empty()) throw CanConfigError(building.source + ": --interface: no interface given");
  const std::vector<std::string> known = building.interfaces();
  std::string known_text;
  for (const auto& k : known) known_text += (known_text.empty() ? "" : ", ") + k;
  for (const auto& i : interfaces)
    if (std::find(known.begin(), known.end(), i) == known.end())
      throw CanConfigError(building.source + ": --interface " + i + ": no cylinder of the building is on " + i +
                           " (its interfaces: " + known_text + ")");
  group_.cylinders.clear();
  for (std::size_t k = 0; k < building.cylinders.size(); ++k) {
    const auto& c = building.cylinders[k];
    if (std::find(interfaces.begin(), interfaces.end(), c.interface) == interfaces.end()) continue;
    group_.cylinders.push_back(c);
    indices_.push_back(k);
  }
}

CommandSample CylinderGroup::narrow(const CommandSample& full) const {
  CommandSample g = full;
  g.force_N.clear();
  if (full.force_N.size() != width_) {
    g.rejected = std::to_string(full.force_N.size()) + " forces for the building's " + std::to_string(width_) +
                 " cylinders (this gateway drives " + describe() + ")";
    return g;
  }
  g.force_N.reserve(indices_.size());
  for (std::size_t k : indices_) g.force_N.push_back(full.force_N[k]);
  // The plan row by row.
  g.plan_force_N.clear();
  if (full.plan_force_N.size() % width_ != 0) {
    g.rejected = "a plan of " + std::to_string(full.plan_force_N.size()) + " forces, not whole rows of the building's " +
                 std::to_string(width_) + " cylinders";
    return g;
  }
  for (std::size_t r = 0; r < full.plan_force_N.size() / width_; ++r)
    for (std::size_t k : indices_) g.plan_force_N.push_back(full.plan_force_N[r * width_ + k]);
  return g;
}

StateSample CylinderGroup::widen(const StateSample& s) const {
  StateSample w = s;
  w.force_N.assign(width_, 0.0);
  w.stroke_m.assign(width_, 0.0);
  w.status.assign(width_, hil::dds::kStatusNotCarried);
  for (std::size_t j = 0; j < indices_.size(); ++j) {
    const std::size_t k = indices_[j];
    if (j < s.force_N.size()) w.force_N[k] = s.force_N[j];
    if (j < s.stroke_m.size()) w.stroke_m[k] = s.stroke_m[j];
    // A carried byte never has the not-carried bit (the Gateway's bytes never set it).
    if (j < s.status.size()) w.status[k] = static_cast<uint8_t>(s.status[j] & ~hil::dds::kStatusNotCarried);
  }
  return w;
}

std::string CylinderGroup::describe() const {
  std::string t = interfaces_.size() == 1 ? "interface " : "interfaces ";
  for (std::size_t i = 0; i < interfaces_.size(); ++i) t += (i ? ", " : "") + interfaces_[i];
  return t + ": " + std::to_string(indices_.size()) + " of " + std::to_string(width_) + " cylinders";
}

bool GroupGatewayIo::take_command(CommandSample& command, std::chrono::milliseconds timeout) {
  CommandSample full;
  if (!inner_.take_command(full, timeout)) return false;
  command = group_.narrow(full);
  return true;
}

}  // namespace hil::can
