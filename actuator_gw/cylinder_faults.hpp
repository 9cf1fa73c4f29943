#pragma once
// What a FaultCommand on system/fault asks of cylinder_sim (docs/actuator_gw.md, "Configuration and use"):
//   target  "cylinder_sim" (every cylinder), a cylinder name ("A03") or "cylinder_sim/<name>"
//   kind    "stuck" | "pressure_loss" | "silent" | "clear" (clears every fault of the target)
// A target that is neither is another process's fault (kNotOurs: nothing to say). An unknown cylinder under
// "cylinder_sim/..." or an unknown kind is rejected with the text of its kFaultCommandRejected event. Pure
// (cylinder_sim_main.cpp applies the verdict to its nodes); tested in tests/actuator_gw/can_process_test.cpp.
#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "actuator_gw/cylinder_node.hpp"

namespace hil::can {

// The fault kinds by name, in the order "clear" resets them.
const std::map<std::string, CylinderFault>& cylinder_fault_kinds();

struct CylinderFaultRequest {
  enum class Verdict { kNotOurs, kRejected, kApply };
  Verdict verdict = Verdict::kNotOurs;
  std::string rejection;                // kRejected: why
  std::vector<std::size_t> cylinders;   // kApply: indices into the names given, in their order
  bool clear = false;                   // kApply: clear every fault of those cylinders
  CylinderFault fault = CylinderFault::kStuck;  // kApply, !clear: the fault to set
};

// `names`: the cylinders this cylinder_sim simulates.
CylinderFaultRequest resolve_cylinder_fault(const std::string& target, const std::string& kind,
                                            const std::vector<std::string>& names);

}  // namespace hil::can
