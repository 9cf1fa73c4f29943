#include "actuator_gw/can_config.hpp"

#include <toml++/toml.h>

#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "actuator_gw/can_codec.hpp"
#include "model/building.hpp"
#include "model/toml_text.hpp"

namespace hil::can {
namespace {

double number(const toml::table& t, const char* key, const std::string& where, std::optional<double> fallback) {
  const toml::node* n = t.get(key);
  if (!n) {
    if (fallback) return *fallback;
    throw CanConfigError(where + ": missing key '" + key + "'");
  }
  if (auto v = n->value<double>()) return *v;
  throw CanConfigError(where + ": key '" + key + "' must be a number");
}

std::string text(const toml::table& t, const char* key, const std::string& where) {
  const toml::node* n = t.get(key);
  if (!n) throw CanConfigError(where + ": missing key '" + key + "'");
  if (auto v = n->value<std::string>()) return *v;
  throw CanConfigError(where + ": key '" + key + "' must be a string");
}

CanConfig from_cylinder_table(const toml::table& root, const std::string& origin) {
  CanConfig c;
  c.source = origin;
  static const std::set<std::string> top_keys = {"control_period_s", "heartbeat_period_s", "bitrate_bps", "cylinder"};
  static const std::set<std::string> cyl_keys = {"name", "interface", "node_id", "force_max_N", "time_constant_s",
                                                 "rate_limit_N_per_s"};
  for (const auto& [k, v] : root) {
    if (!top_keys.count(std::string(k.str())))
      throw CanConfigError(origin + ": unknown key '" + std::string(k.str()) +
                               "'; allowed: control_period_s, heartbeat_period_s, bitrate_bps, cylinder");
  }
  if (root.get("control_period_s")) c.control_period_s = number(root, "control_period_s", origin, std::nullopt);
  c.heartbeat_period_s = number(root, "heartbeat_period_s", origin, CanConfig::kDefaultHeartbeatPeriod_s);
  c.bitrate_bps = number(root, "bitrate_bps", origin, CanConfig::kDefaultBitrate_bps);
  const toml::array* cylinders = root.get_as<toml::array>("cylinder");
  if (!cylinders) throw CanConfigError(origin + ": 'cylinder' must be an array of tables");
  std::size_t i = 0;
  for (const toml::node& n : *cylinders) {
    const std::string where = origin + ": cylinder[" + std::to_string(i++) + "]";
    const toml::table* t = n.as_table();
    if (!t) throw CanConfigError(where + " must be a table");
    for (const auto& [k, v] : *t) {
      if (!cyl_keys.count(std::string(k.str())))
        throw CanConfigError(where + ": unknown key '" + std::string(k.str()) +
                                 "'; allowed: name, interface, node_id, force_max_N, time_constant_s, rate_limit_N_per_s");
    }
    CylinderSpec s;
    s.name = text(*t, "name", where);
    s.interface = text(*t, "interface", where);
    const toml::node* id = t->get("node_id");
    if (!id || !id->is_integer()) throw CanConfigError(where + ": 'node_id' must be an integer 1..127");
    s.node_id = static_cast<int>(*id->value<int64_t>());
    s.dynamics.force_max_N = number(*t, "force_max_N", where, std::nullopt);
    s.dynamics.time_constant_s = number(*t, "time_constant_s", where, CylinderDynamicsParams::kDefaultTimeConstant_s);
    s.dynamics.rate_limit_N_per_s =
        number(*t, "rate_limit_N_per_s", where, CylinderDynamicsParams::kDefaultRateLimit_N_per_s);
    c.cylinders.push_back(s);
  }
  return c;
}

CanConfig from_building(const hil::model::Building& b, const std::string& origin) {
  CanConfig c;
  c.source = origin;
  for (const auto& a : b.actuators) {
    CylinderSpec s;
    s.name = a.name;
    s.interface = a.can_interface;
    s.node_id = a.can_node_id;
    s.dynamics.force_max_N = a.force_max_N;
    if (a.time_constant_s) s.dynamics.time_constant_s = *a.time_constant_s;
    if (a.rate_limit_N_per_s) s.dynamics.rate_limit_N_per_s = *a.rate_limit_N_per_s;
    c.cylinders.push_back(s);
  }
  return c;
}

void check(const CanConfig& c) {
  if (const std::string e = c.validate(); !e.empty()) throw CanConfigError(e);
}

}  // namespace

std::vector<std::string> CanConfig::interfaces() const {
  std::vector<std::string> out;
  for (const auto& s : cylinders) {
    bool seen = false;
    for (const auto& i : out) seen = seen || i == s.interface;
    if (!seen) out.push_back(s.interface);
  }
  return out;
}

std::string CanConfig::validate() const {
  std::ostringstream e;
  if (cylinders.empty()) e << source << ": no cylinders configured\n";
  std::set<std::pair<std::string, int>> ids;
  std::set<std::string> names;
  for (std::size_t i = 0; i < cylinders.size(); ++i) {
    const CylinderSpec& s = cylinders[i];
    const std::string where = source + ": cylinder " + std::to_string(i) + " '" + s.name + "'";
    if (s.interface.empty()) e << where << ": no CAN interface (set can_interface / interface)\n";
    if (!valid_node_id(static_cast<uint32_t>(s.node_id)))
      e << where << ": node id " << s.node_id << " not in 1..127\n";
    if (!ids.insert({s.interface, s.node_id}).second)
      e << where << ": node id " << s.node_id << " used twice on " << s.interface << "\n";
    if (!names.insert(s.name).second) e << where << ": name used twice\n";
    if (const std::string d = s.dynamics.validate(); !d.empty()) e << where << ": " << d << "\n";
    if (s.dynamics.force_max_N > kMaxWireForce_N) e << where << ": force_max_N beyond the protocol's 8388607 N\n";
  }
  if (control_period_s && !(*control_period_s > 0.0)) e << source << ": control_period_s must be > 0\n";
  if (!(heartbeat_period_s > 0.0)) e << source << ": heartbeat_period_s must be > 0\n";
  if (!(bitrate_bps > 0.0)) e << source << ": bitrate_bps must be > 0\n";
  std::string s = e.str();
  if (!s.empty() && s.back() == '\n') s.pop_back();
  return s;
}

CanConfig parse_can_config_string(const std::string& toml_text, const std::string& origin) {
  toml::table root;
  try {
    root = hil::model::parse_toml(toml_text, origin);
  } catch (const hil::model::TomlSyntaxError& err) {
    std::ostringstream s;
    s << origin << ": TOML syntax error at line " << err.line() << ": " << err.what();
    throw CanConfigError(s.str());
  }
  CanConfig c;
  if (root.get("cylinder")) {
    c = from_cylinder_table(root, origin);
  } else if (root.get("actuator")) {
    c = from_building(hil::model::parse_building_string(toml_text, origin), origin);
  } else {
    throw CanConfigError(origin + ": neither a cylinder file ('cylinder = [...]') nor a building file "
                             "('actuator = [...]')");
  }
  check(c);
  return c;
}

CanConfig load_can_config(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw CanConfigError("cannot read CAN configuration " + path + " (a building file or cylinder file)");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_can_config_string(ss.str(), path);
}

}  // namespace hil::can
