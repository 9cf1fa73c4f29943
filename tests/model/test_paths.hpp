#pragma once
// Paths for the model tests (ctest runs them from the source root and sets HIL_SOURCE_DIR).
#include <cstdlib>
#include <string>

namespace hil::test {
inline std::string paper_building() {
  const char* d = std::getenv("HIL_SOURCE_DIR");
  return std::string(d ? d : ".") + "/deploy/buildings/paper-6storey.toml";
}
}  // namespace hil::test
