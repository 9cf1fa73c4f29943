// Fuzz target: the building file parser and the model assembly (model/building.hpp). Properties: any input
// either parses or is rejected with a BuildingError (never another exception, a crash or a hang); a parsed
// building either assembles or is rejected with a BuildingError; an assembled model is finite and has the
// sizes it claims.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "model/building.hpp"

namespace {
[[noreturn]] void violated(const char* what) {
  std::fprintf(stderr, "building fuzz property violated: %s\n", what);
  std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size > 32768) return 0;  // keep every input fast: the parser is linear, assembly is cubic in nodes
  const std::string text(reinterpret_cast<const char*>(data), size);
  hil::model::Building building;
  try {
    building = hil::model::parse_building_string(text, "<fuzz>");
  } catch (const hil::model::BuildingError&) {
    return 0;
  } catch (...) {
    violated("parse_building_string threw something other than BuildingError");
  }
  if (building.nodes.size() > 60) return 0;  // assembly cost, not a property
  try {
    const hil::model::PhModel m = hil::model::assemble_model(building);
    if (m.n_state() != 2 * m.n_dof()) violated("n_state != 2 n_dof");
    if (!m.M.allFinite() || !m.K.allFinite() || !m.x0.allFinite()) violated("non-finite matrices");
    if (m.n_inputs() != static_cast<int>(m.actuators.size())) violated("inputs != actuators");
  } catch (const hil::model::BuildingError&) {
  } catch (...) {
    violated("assemble_model threw something other than BuildingError");
  }
  return 0;
}
