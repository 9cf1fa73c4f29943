#include "idl/registry_text.hpp"

#include <nlohmann/json.hpp>

#include <cctype>
#include <sstream>
#include <vector>

#include "idl/registry.hpp"

namespace hil::registry {
namespace {

// "[gap_ms, seed]" -> {"gap_ms", "seed"}; "[] or [probability]" -> {"probability"}.
std::vector<std::string> param_names(std::string_view text) {
  std::vector<std::string> names;
  std::string word;
  bool inside = false;
  for (char ch : text) {
    if (ch == '[') inside = true;
    if (inside && (std::isalnum(static_cast<unsigned char>(ch)) || ch == '_')) {
      word += ch;
    } else if (!word.empty()) {
      names.push_back(word);
      word.clear();
    }
    if (ch == ']') inside = false;
  }
  return names;
}

// A Markdown table cell: pipes escaped.
std::string cell(std::string_view s) {
  std::string out;
  for (char ch : s) {
    if (ch == '|') out += '\\';
    out += ch;
  }
  return out;
}

}  // namespace

std::string to_json() {
  nlohmann::ordered_json j;
  j["health_codes"] = nlohmann::json::array();
  for (const auto& h : health_codes())
    j["health_codes"].push_back({{"code", h.code},
                                 {"name", h.name},
                                 {"severity", severity_name(h.severity)},
                                 {"source", h.source},
                                 {"meaning", h.meaning}});
  j["exit_codes"] = nlohmann::json::array();
  for (const auto& e : exit_codes())
    j["exit_codes"].push_back({{"code", e.code}, {"name", e.name}, {"meaning", e.meaning}});
  j["fault_kinds"] = nlohmann::json::array();
  for (const auto& f : fault_kinds())
    j["fault_kinds"].push_back({{"kind", f.kind},
                                {"performer", performer_name(f.performer)},
                                {"target", f.target},
                                {"params", param_names(f.params)},
                                {"params_text", f.params},
                                {"meaning", f.meaning}});
  return j.dump(2) + "\n";
}

std::string to_markdown() {
  std::ostringstream md;
  md << "# Registry: health codes, exit codes, fault kinds\n\n"
        "Generated from `idl/registry.hpp` by `build/bin/hil-registry --markdown`; do not edit by hand "
        "(registry_test fails when this page and the header differ). The build also writes the same tables "
        "as JSON to `build/share/hil/registry.json`, which the launcher and the report read.\n\n"
        "A scenario names a health code by number or by name (`code = 811` or "
        "`code = \"actuator_gw.link_down\"`); the launcher rejects names and numbers that are not here.\n\n"
        "## Health codes\n\n"
        "Severity is the most severe a code is raised with; the meaning says when it is raised lower.\n\n"
        "| Code | Name | Severity | Source | Meaning |\n|---:|---|---|---|---|\n";
  for (const auto& h : health_codes())
    md << "| " << h.code << " | `" << h.name << "` | " << severity_name(h.severity) << " | " << h.source << " | "
       << cell(h.meaning) << " |\n";
  md << "\n## Exit codes\n\nEvery executable of the testbench exits with these.\n\n"
        "| Code | Name | Meaning |\n|---:|---|---|\n";
  for (const auto& e : exit_codes()) md << "| " << e.code << " | `" << e.name << "` | " << cell(e.meaning) << " |\n";
  md << "\n## Fault kinds\n\nWhat a scenario's `[[fault]]` may name as `kind`, who carries it out, and what its "
        "`target` names (process: a `[[process]]` name; process_in_host: one on a `[host.*]` namespace; "
        "can_interface: one of the scenario's CAN interfaces; plant_sim_sensor: `plant_sim` or "
        "`plant_sim:SENSOR`; cylinder: `cylinder_sim`, an actuator name such as `A03`, or `cylinder_sim/A03`; "
        "rogue_trigger: a hil-rogue's `--on-fault` name; fault_target: a plant_sim_sensor or a cylinder).\n\n"
        "| Kind | Performer | Target | Parameters | Meaning |\n|---|---|---|---|---|\n";
  for (const auto& f : fault_kinds())
    md << "| `" << f.kind << "` | " << performer_name(f.performer) << " | " << f.target << " | "
       << (f.params.empty() ? "none" : cell(f.params)) << " | " << cell(f.meaning) << " |\n";
  return md.str();
}

}  // namespace hil::registry
