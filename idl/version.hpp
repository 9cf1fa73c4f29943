#pragma once
// The project's version (CMakeLists.txt project()) and the commit it was built from (git describe; "-dirty"
// when the tree had changes; "unknown" outside a git checkout). Written at every build by
// cmake/HilVersion.cmake; every executable links it (hil_add_executable) and answers --version with it
// (idl/cli_parse.hpp).
#include <string>

namespace hil {

const char* project_version();
const char* project_commit();
inline std::string version_line(const std::string& program) {
  return program + " " + project_version() + " (commit " + project_commit() + ")";
}

}  // namespace hil
