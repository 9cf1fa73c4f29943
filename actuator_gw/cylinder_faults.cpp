#include "actuator_gw/cylinder_faults.hpp"

namespace hil::can {

const std::map<std::string, CylinderFault>& cylinder_fault_kinds() {
  static const std::map<std::string, CylinderFault> kinds = {{"stuck", CylinderFault::kStuck},
                                                             {"pressure_loss", CylinderFault::kPressureLoss},
                                                             {"silent", CylinderFault::kSilent}};
  return kinds;
}

CylinderFaultRequest resolve_cylinder_fault(const std::string& full_target, const std::string& kind,
                                            const std::vector<std::string>& names) {
  static const std::string kProcess = "cylinder_sim", kPrefix = kProcess + "/";
  CylinderFaultRequest r;
  const bool prefixed = full_target.rfind(kPrefix, 0) == 0;
  const std::string target = prefixed ? full_target.substr(kPrefix.size()) : full_target;
  for (std::size_t i = 0; i < names.size(); ++i)
    if (target == kProcess || target == names[i]) r.cylinders.push_back(i);
  if (r.cylinders.empty()) {
    if (target == kProcess || prefixed) {
      r.verdict = CylinderFaultRequest::Verdict::kRejected;
      r.rejection = "fault command for unknown cylinder '" + full_target + "' ignored";
    }
    return r;  // else a fault for another process
  }
  r.clear = kind == "clear";
  const auto& kinds = cylinder_fault_kinds();
  const auto k = kinds.find(kind);
  if (!r.clear && k == kinds.end()) {
    r.verdict = CylinderFaultRequest::Verdict::kRejected;
    r.rejection = "fault kind '" + kind + "' unknown (stuck, pressure_loss, silent, clear); ignored";
    r.cylinders.clear();
    return r;
  }
  if (!r.clear) r.fault = k->second;
  r.verdict = CylinderFaultRequest::Verdict::kApply;
  return r;
}

}  // namespace hil::can
