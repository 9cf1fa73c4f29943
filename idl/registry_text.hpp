#pragma once
// The registry (idl/registry.hpp) as text: JSON for the launcher and the report, Markdown for docs/registry.md.
#include <string>

namespace hil::registry {

std::string to_json();
std::string to_markdown();

}  // namespace hil::registry
