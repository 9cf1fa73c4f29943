// Building file parser (TOML, toml++) and FEM assembly. The format is documented in
// docs/building-format.md, "Building file format (TOML)"; the element matrices follow docs/paper-6storey.md (ph_fem).
#include "model/building.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <toml++/toml.h>

#include "model/toml_text.hpp"

#include "model/fem_elements.hpp"

namespace hil::model {

namespace {

std::string format_error(const std::string& file, const std::string& key, int line, const std::string& what) {
  std::ostringstream s;
  s << file;
  if (line > 0) s << ":" << line;
  s << ": ";
  if (!key.empty()) s << "key '" << key << "': ";
  s << what;
  return s.str();
}

constexpr const char* kComponentNames[6] = {"ux", "uy", "uz", "rx", "ry", "rz"};
// A DOF whose mass is below this fraction of the largest diagonal mass counts as massless.
constexpr double kMinRelativeDiagonalMass = 1e-12;

int line_of(const toml::node* node) {
  if (node == nullptr) return 0;
  return static_cast<int>(node->source().begin.line);
}

// Reads values from the TOML tree and throws BuildingError with the key path and line on any problem.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& key, const toml::node* at, const std::string& what) const {
    throw BuildingError(file_, key, line_of(at), what);
  }
  [[noreturn]] void fail(const std::string& key, int line, const std::string& what) const {
    throw BuildingError(file_, key, line, what);
  }

  const toml::table* table(const toml::table& parent, const std::string& parent_key, const std::string& key,
                           bool required) const {
    const toml::node* n = parent.get(key);
    const std::string path = join(parent_key, key);
    if (n == nullptr) {
      if (required) fail(path, &parent, "missing table [" + path + "]; add it (see docs/building-format.md, \"Building file format (TOML)\")");
      return nullptr;
    }
    if (!n->is_table()) fail(path, n, "must be a table");
    return n->as_table();
  }

  const toml::array* array(const toml::table& parent, const std::string& parent_key, const std::string& key,
                           bool required) const {
    const toml::node* n = parent.get(key);
    const std::string path = join(parent_key, key);
    if (n == nullptr) {
      if (required) fail(path, &parent, "missing array '" + path + "'; add it (see docs/building-format.md, \"Building file format (TOML)\")");
      return nullptr;
    }
    if (!n->is_array()) fail(path, n, "must be an array");
    return n->as_array();
  }

  const toml::table& element_table(const toml::array& arr, std::size_t i, const std::string& key) const {
    const toml::node& n = arr[i];
    if (!n.is_table()) fail(key + "[" + std::to_string(i) + "]", &n, "must be a table { ... }");
    return *n.as_table();
  }

  double number(const toml::table& t, const std::string& parent_key, const std::string& key, bool required,
                double fallback = 0.0) const {
    const toml::node* n = t.get(key);
    const std::string path = join(parent_key, key);
    if (n == nullptr) {
      if (required) fail(path, &t, "missing number '" + key + "'");
      return fallback;
    }
    return as_number(*n, path);
  }

  double as_number(const toml::node& n, const std::string& path) const {
    if (auto v = n.value<double>()) {
      if (!std::isfinite(*v)) fail(path, &n, "must be finite");
      return *v;
    }
    fail(path, &n, "must be a number");
  }

  std::int64_t integer(const toml::table& t, const std::string& parent_key, const std::string& key, bool required,
                       std::int64_t fallback = 0) const {
    const toml::node* n = t.get(key);
    const std::string path = join(parent_key, key);
    if (n == nullptr) {
      if (required) fail(path, &t, "missing integer '" + key + "'");
      return fallback;
    }
    if (!n->is_integer()) fail(path, n, "must be an integer");
    return n->as_integer()->get();
  }

  std::string string(const toml::table& t, const std::string& parent_key, const std::string& key, bool required,
                     const std::string& fallback = "") const {
    const toml::node* n = t.get(key);
    const std::string path = join(parent_key, key);
    if (n == nullptr) {
      if (required) fail(path, &t, "missing string '" + key + "'");
      return fallback;
    }
    if (!n->is_string()) fail(path, n, "must be a string");
    return n->as_string()->get();
  }

  bool boolean(const toml::table& t, const std::string& parent_key, const std::string& key, bool fallback) const {
    const toml::node* n = t.get(key);
    if (n == nullptr) return fallback;
    if (!n->is_boolean()) fail(join(parent_key, key), n, "must be true or false");
    return n->as_boolean()->get();
  }

  // A fixed-length (or, with n < 0, any-length) array of numbers.
  Eigen::VectorXd vector(const toml::table& t, const std::string& parent_key, const std::string& key, int n,
                         bool required) const {
    const toml::node* node = t.get(key);
    const std::string path = join(parent_key, key);
    if (node == nullptr) {
      if (required) fail(path, &t, "missing array '" + key + "'");
      return Eigen::VectorXd();
    }
    const toml::array* arr = node->as_array();
    if (arr == nullptr) fail(path, node, "must be an array of numbers");
    if (n >= 0 && static_cast<int>(arr->size()) != n)
      fail(path, node, "must have " + std::to_string(n) + " entries, has " + std::to_string(arr->size()));
    Eigen::VectorXd v(static_cast<Eigen::Index>(arr->size()));
    for (std::size_t i = 0; i < arr->size(); ++i)
      v(static_cast<Eigen::Index>(i)) = as_number((*arr)[i], path + "[" + std::to_string(i) + "]");
    return v;
  }

  // Rejects keys the format does not know (catches typos such as `densty_kg_m3`).
  void only_keys(const toml::table& t, const std::string& parent_key, std::initializer_list<const char*> allowed) const {
    for (auto&& [k, v] : t) {
      const std::string key(k.str());
      bool ok = false;
      for (const char* a : allowed) ok = ok || key == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(join(parent_key, key), &v, "unknown key; allowed here: " + list);
      }
    }
  }

  static std::string join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "." + b; }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

int component_from_name(const std::string& s) {
  for (int c = 0; c < 6; ++c)
    if (s == kComponentNames[c]) return c;
  return -1;
}

Building parse_table(const toml::table& root, const std::string& origin) {
  Reader rd(origin);
  Building b;
  b.source_path = origin;
  rd.only_keys(root, "", {"building", "material", "section", "node", "support", "element", "damping", "actuator",
                          "sensor", "initial_condition", "reduction"});

  // [building]
  const toml::table* meta = rd.table(root, "", "building", true);
  rd.only_keys(*meta, "building", {"name", "description"});
  b.name = rd.string(*meta, "building", "name", true);
  b.description = rd.string(*meta, "building", "description", false);

  // material = [ {...}, ... ]
  std::map<std::string, int> material_index, section_index;
  const toml::array* mats = rd.array(root, "", "material", true);
  for (std::size_t i = 0; i < mats->size(); ++i) {
    const std::string key = "material[" + std::to_string(i) + "]";
    const toml::table& t = rd.element_table(*mats, i, "material");
    rd.only_keys(t, key, {"name", "E_Pa", "G_Pa", "poisson", "density_kg_m3"});
    Material m;
    m.name = rd.string(t, key, "name", true);
    m.E_Pa = rd.number(t, key, "E_Pa", true);
    if (!(m.E_Pa > 0.0)) rd.fail(key + ".E_Pa", t.get("E_Pa"), "must be positive");
    if (t.contains("G_Pa")) {
      m.G_Pa = rd.number(t, key, "G_Pa", true);
    } else {
      const double nu = rd.number(t, key, "poisson", false, -2.0);
      if (nu == -2.0) rd.fail(key, &t, "give either G_Pa or poisson (G = E / (2 (1 + poisson)))");
      if (!(nu > -1.0 && nu < 0.5)) rd.fail(key + ".poisson", t.get("poisson"), "must lie in (-1, 0.5)");
      m.G_Pa = m.E_Pa / (2.0 * (1.0 + nu));
    }
    if (!(m.G_Pa > 0.0)) rd.fail(key + ".G_Pa", t.get("G_Pa"), "must be positive");
    m.density_kg_m3 = rd.number(t, key, "density_kg_m3", true);
    if (!(m.density_kg_m3 > 0.0)) rd.fail(key + ".density_kg_m3", t.get("density_kg_m3"), "must be positive");
    if (material_index.count(m.name)) rd.fail(key + ".name", t.get("name"), "duplicate material name '" + m.name + "'");
    material_index[m.name] = static_cast<int>(b.materials.size());
    b.materials.push_back(m);
  }

  // section = [ {...}, ... ]
  const toml::array* secs = rd.array(root, "", "section", true);
  for (std::size_t i = 0; i < secs->size(); ++i) {
    const std::string key = "section[" + std::to_string(i) + "]";
    const toml::table& t = rd.element_table(*secs, i, "section");
    rd.only_keys(t, key, {"name", "A_m2", "Iy_m4", "Iz_m4", "It_m4"});
    Section s;
    s.name = rd.string(t, key, "name", true);
    s.A_m2 = rd.number(t, key, "A_m2", true);
    if (!(s.A_m2 > 0.0)) rd.fail(key + ".A_m2", t.get("A_m2"), "must be positive");
    s.Iy_m4 = rd.number(t, key, "Iy_m4", false);
    s.Iz_m4 = rd.number(t, key, "Iz_m4", false);
    s.It_m4 = rd.number(t, key, "It_m4", false);
    if (s.Iy_m4 < 0.0 || s.Iz_m4 < 0.0 || s.It_m4 < 0.0) rd.fail(key, &t, "Iy_m4, Iz_m4 and It_m4 must not be negative");
    if (section_index.count(s.name)) rd.fail(key + ".name", t.get("name"), "duplicate section name '" + s.name + "'");
    section_index[s.name] = static_cast<int>(b.sections.size());
    b.sections.push_back(s);
  }

  // node = [ { id = 1, xyz_m = [x, y, z] }, ... ]
  std::map<std::int64_t, int> node_index;
  const toml::array* nodes = rd.array(root, "", "node", true);
  if (nodes->empty()) rd.fail("node", nodes, "needs at least two nodes");
  for (std::size_t i = 0; i < nodes->size(); ++i) {
    const std::string key = "node[" + std::to_string(i) + "]";
    const toml::table& t = rd.element_table(*nodes, i, "node");
    rd.only_keys(t, key, {"id", "xyz_m"});
    const std::int64_t id = rd.integer(t, key, "id", true);
    if (node_index.count(id)) rd.fail(key + ".id", t.get("id"), "duplicate node id " + std::to_string(id));
    node_index[id] = static_cast<int>(b.nodes.size());
    b.node_ids.push_back(static_cast<int>(id));
    b.nodes.push_back(rd.vector(t, key, "xyz_m", 3, true));
  }
  auto node_ref = [&](const toml::table& t, const std::string& key, const std::string& field) {
    const std::int64_t id = rd.integer(t, key, field, true);
    auto it = node_index.find(id);
    if (it == node_index.end())
      rd.fail(Reader::join(key, field), t.get(field), "node " + std::to_string(id) + " is not in the node list");
    return it->second;
  };

  // element = [ { id, type = "beam"|"link", nodes = [a, b], material, section, orientation?, group? }, ... ]
  std::map<std::int64_t, int> element_index;
  const toml::array* elems = rd.array(root, "", "element", true);
  for (std::size_t i = 0; i < elems->size(); ++i) {
    const std::string key = "element[" + std::to_string(i) + "]";
    const toml::table& t = rd.element_table(*elems, i, "element");
    rd.only_keys(t, key, {"id", "type", "nodes", "material", "section", "orientation", "group"});
    Element e;
    const std::int64_t id = rd.integer(t, key, "id", true);
    if (element_index.count(id)) rd.fail(key + ".id", t.get("id"), "duplicate element id " + std::to_string(id));
    e.id = static_cast<int>(id);
    const std::string type = rd.string(t, key, "type", true);
    if (type == "beam") e.type = ElementType::kBeam;
    else if (type == "link") e.type = ElementType::kLink;
    else rd.fail(key + ".type", t.get("type"), "unknown element type '" + type + "'; use \"beam\" or \"link\"");
    const toml::node* nn = t.get("nodes");
    if (nn == nullptr) rd.fail(key + ".nodes", &t, "missing 'nodes = [a, b]'");
    const toml::array* na = nn->as_array();
    if (na == nullptr || na->size() != 2 || !(*na)[0].is_integer() || !(*na)[1].is_integer())
      rd.fail(key + ".nodes", nn, "must be two node ids [a, b]");
    int ends[2];
    for (int k = 0; k < 2; ++k) {
      const std::int64_t nid = (*na)[static_cast<std::size_t>(k)].as_integer()->get();
      auto it = node_index.find(nid);
      if (it == node_index.end()) rd.fail(key + ".nodes", nn, "node " + std::to_string(nid) + " is not in the node list");
      ends[k] = it->second;
    }
    e.node_a = ends[0];
    e.node_b = ends[1];
    if ((b.nodes[e.node_b] - b.nodes[e.node_a]).norm() < fem::kMinElementLength_m)
      rd.fail(key + ".nodes", nn, "the element has (nearly) zero length; its nodes coincide");
    const std::string mat = rd.string(t, key, "material", true);
    if (!material_index.count(mat)) rd.fail(key + ".material", t.get("material"), "unknown material '" + mat + "'");
    e.material = material_index[mat];
    const std::string sec = rd.string(t, key, "section", true);
    if (!section_index.count(sec)) rd.fail(key + ".section", t.get("section"), "unknown section '" + sec + "'");
    e.section = section_index[sec];
    if (e.type == ElementType::kBeam) {
      const Section& s = b.sections[e.section];
      if (!(s.Iy_m4 > 0.0 && s.Iz_m4 > 0.0 && s.It_m4 > 0.0))
        rd.fail(key + ".section", t.get("section"),
                "a beam needs a section with positive Iy_m4, Iz_m4 and It_m4 ('" + sec + "' lacks one)");
    }
    if (t.contains("orientation")) {
      if (e.type != ElementType::kBeam) rd.fail(key + ".orientation", t.get("orientation"), "only beams take an orientation");
      e.orientation = rd.vector(t, key, "orientation", 3, true);
      const Eigen::Vector3d axis = (b.nodes[e.node_b] - b.nodes[e.node_a]).normalized();
      if (e.orientation.cross(axis).norm() < fem::kMinOrientationSine * e.orientation.norm())
        rd.fail(key + ".orientation", t.get("orientation"), "must not be parallel to the element axis");
    }
    e.group = rd.string(t, key, "group", false);
    element_index[id] = static_cast<int>(b.elements.size());
    b.elements.push_back(e);
  }
  if (b.elements.empty()) rd.fail("element", elems, "needs at least one element");
  {
    std::vector<bool> used(b.nodes.size(), false);
    for (const Element& e : b.elements) used[static_cast<std::size_t>(e.node_a)] = used[static_cast<std::size_t>(e.node_b)] = true;
    for (std::size_t i = 0; i < used.size(); ++i)
      if (!used[i])
        rd.fail("node[" + std::to_string(i) + "]", &(*nodes)[i],
                "node " + std::to_string(b.node_ids[i]) + " is not connected to any element; connect or remove it");
  }
  auto element_ref = [&](const toml::table& t, const std::string& key, const std::string& field) {
    const std::int64_t id = rd.integer(t, key, field, true);
    auto it = element_index.find(id);
    if (it == element_index.end())
      rd.fail(Reader::join(key, field), t.get(field), "element " + std::to_string(id) + " is not in the element list");
    return it->second;
  };

  // support = [ { node, fixed = ["ux", ...] }, ... ]
  if (const toml::array* sups = rd.array(root, "", "support", false)) {
    std::set<int> seen;
    for (std::size_t i = 0; i < sups->size(); ++i) {
      const std::string key = "support[" + std::to_string(i) + "]";
      const toml::table& t = rd.element_table(*sups, i, "support");
      rd.only_keys(t, key, {"node", "fixed"});
      Support s;
      s.node = node_ref(t, key, "node");
      if (!seen.insert(s.node).second) rd.fail(key + ".node", t.get("node"), "node already has a support; merge the two");
      const toml::array* f = rd.array(t, key, "fixed", true);
      for (std::size_t k = 0; k < f->size(); ++k) {
        const toml::node& c = (*f)[k];
        const int comp = c.is_string() ? component_from_name(c.as_string()->get()) : -1;
        if (comp < 0) rd.fail(key + ".fixed", &c, "entries must be \"ux\", \"uy\", \"uz\", \"rx\", \"ry\" or \"rz\"");
        s.fixed[static_cast<std::size_t>(comp)] = true;
      }
      b.supports.push_back(s);
    }
  }

  // [damping]
  if (const toml::table* d = rd.table(root, "", "damping", false)) {
    rd.only_keys(*d, "damping", {"rayleigh_alpha_per_s", "rayleigh_beta_s"});
    b.rayleigh_alpha_per_s = rd.number(*d, "damping", "rayleigh_alpha_per_s", false);
    b.rayleigh_beta_s = rd.number(*d, "damping", "rayleigh_beta_s", false);
    if (b.rayleigh_alpha_per_s < 0.0 || b.rayleigh_beta_s < 0.0)
      rd.fail("damping", d, "Rayleigh coefficients must not be negative (D must be positive semidefinite)");
  }

  // actuator = [ { name, element, force_max_N, can_interface, can_node_id [, time_constant_s,
  //                rate_limit_N_per_s] }, ... ]
  std::map<std::string, int> actuator_index;
  if (const toml::array* acts = rd.array(root, "", "actuator", false)) {
    std::set<std::pair<std::string, std::int64_t>> can_ids;
    for (std::size_t i = 0; i < acts->size(); ++i) {
      const std::string key = "actuator[" + std::to_string(i) + "]";
      const toml::table& t = rd.element_table(*acts, i, "actuator");
      rd.only_keys(t, key, {"name", "element", "force_max_N", "can_interface", "can_node_id", "time_constant_s",
                            "rate_limit_N_per_s"});
      ActuatorSpec a;
      a.name = rd.string(t, key, "name", true);
      if (actuator_index.count(a.name)) rd.fail(key + ".name", t.get("name"), "duplicate actuator name '" + a.name + "'");
      a.element = element_ref(t, key, "element");
      a.force_max_N = rd.number(t, key, "force_max_N", true);
      if (!(a.force_max_N > 0.0)) rd.fail(key + ".force_max_N", t.get("force_max_N"), "must be positive");
      a.can_interface = rd.string(t, key, "can_interface", true);
      const std::int64_t cid = rd.integer(t, key, "can_node_id", true);
      if (cid < 1 || cid > 127) rd.fail(key + ".can_node_id", t.get("can_node_id"), "CANopen node ids are 1..127");
      if (!can_ids.insert({a.can_interface, cid}).second)
        rd.fail(key + ".can_node_id", t.get("can_node_id"),
                "node id " + std::to_string(cid) + " is already used on " + a.can_interface);
      a.can_node_id = static_cast<int>(cid);
      if (t.get("time_constant_s")) {
        a.time_constant_s = rd.number(t, key, "time_constant_s", true);
        if (!(*a.time_constant_s >= 0.0) || !std::isfinite(*a.time_constant_s))
          rd.fail(key + ".time_constant_s", t.get("time_constant_s"), "must be a finite value >= 0 (seconds)");
      }
      if (t.get("rate_limit_N_per_s")) {
        a.rate_limit_N_per_s = rd.number(t, key, "rate_limit_N_per_s", true);
        if (!(*a.rate_limit_N_per_s > 0.0))
          rd.fail(key + ".rate_limit_N_per_s", t.get("rate_limit_N_per_s"), "must be positive (N/s)");
      }
      actuator_index[a.name] = static_cast<int>(b.actuators.size());
      b.actuators.push_back(a);
    }
  }

  // sensor = [ { name, kind, actuator | node + component | element, noise_std }, ... ]
  if (const toml::array* sens = rd.array(root, "", "sensor", false)) {
    std::set<std::string> names;
    for (std::size_t i = 0; i < sens->size(); ++i) {
      const std::string key = "sensor[" + std::to_string(i) + "]";
      const toml::table& t = rd.element_table(*sens, i, "sensor");
      rd.only_keys(t, key, {"name", "kind", "actuator", "node", "component", "element", "noise_std"});
      SensorSpec s;
      s.name = rd.string(t, key, "name", true);
      if (!names.insert(s.name).second) rd.fail(key + ".name", t.get("name"), "duplicate sensor name '" + s.name + "'");
      const std::string kind = rd.string(t, key, "kind", true);
      if (kind == "stroke" || kind == "stroke_rate") {
        s.kind = kind == "stroke" ? SensorKind::kStroke : SensorKind::kStrokeRate;
        const std::string act = rd.string(t, key, "actuator", true);
        if (!actuator_index.count(act)) rd.fail(key + ".actuator", t.get("actuator"), "unknown actuator '" + act + "'");
        s.actuator = actuator_index[act];
      } else if (kind == "displacement" || kind == "velocity") {
        s.kind = kind == "displacement" ? SensorKind::kDisplacement : SensorKind::kVelocity;
        s.node = node_ref(t, key, "node");
        const std::string comp = rd.string(t, key, "component", true);
        s.component = component_from_name(comp);
        if (s.component < 0) rd.fail(key + ".component", t.get("component"), "must be ux, uy, uz, rx, ry or rz");
      } else if (kind == "strain") {
        s.kind = SensorKind::kStrain;
        s.element = element_ref(t, key, "element");
      } else {
        rd.fail(key + ".kind", t.get("kind"),
                "unknown sensor kind '" + kind + "'; use stroke, stroke_rate, displacement, velocity or strain");
      }
      s.noise_std = rd.number(t, key, "noise_std", true);
      s.line = line_of(&t);
      if (s.noise_std < 0.0) rd.fail(key + ".noise_std", t.get("noise_std"), "must not be negative");
      b.sensors.push_back(s);
    }
  }

  // [initial_condition]
  if (const toml::table* ic = rd.table(root, "", "initial_condition", false)) {
    const std::string kind = rd.string(*ic, "initial_condition", "kind", true);
    b.initial.line = line_of(ic->get("kind"));
    if (kind == "rest") {
      rd.only_keys(*ic, "initial_condition", {"kind"});
      b.initial.kind = InitialCondition::Kind::kRest;
    } else if (kind == "static_load") {
      rd.only_keys(*ic, "initial_condition", {"kind", "load"});
      b.initial.kind = InitialCondition::Kind::kStaticLoad;
      const toml::array* loads = rd.array(*ic, "initial_condition", "load", true);
      for (std::size_t i = 0; i < loads->size(); ++i) {
        const std::string key = "initial_condition.load[" + std::to_string(i) + "]";
        const toml::table& t = rd.element_table(*loads, i, "initial_condition.load");
        rd.only_keys(t, key, {"node", "force_N", "moment_Nm"});
        NodalLoad l;
        l.node = node_ref(t, key, "node");
        if (t.contains("force_N")) l.load.head<3>() = rd.vector(t, key, "force_N", 3, true);
        if (t.contains("moment_Nm")) l.load.tail<3>() = rd.vector(t, key, "moment_Nm", 3, true);
        b.initial.loads.push_back(l);
      }
    } else if (kind == "state") {
      rd.only_keys(*ic, "initial_condition", {"kind", "q_m", "qdot_m_s"});
      b.initial.kind = InitialCondition::Kind::kState;
      b.initial.q_m = rd.vector(*ic, "initial_condition", "q_m", -1, true);
      b.initial.qdot_m_s = rd.vector(*ic, "initial_condition", "qdot_m_s", -1, false);
      if (b.initial.qdot_m_s.size() == 0) b.initial.qdot_m_s = Eigen::VectorXd::Zero(b.initial.q_m.size());
      if (b.initial.qdot_m_s.size() != b.initial.q_m.size())
        rd.fail("initial_condition.qdot_m_s", ic->get("qdot_m_s"), "must have as many entries as q_m");
    } else {
      rd.fail("initial_condition.kind", ic->get("kind"), "unknown kind '" + kind + "'; use rest, static_load or state");
    }
  }

  // [reduction]
  if (const toml::table* r = rd.table(root, "", "reduction", false)) {
    rd.only_keys(*r, "reduction", {"n_modes", "max_frequency_hz", "static_correction"});
    const std::int64_t nm = rd.integer(*r, "reduction", "n_modes", false, 0);
    if (nm < 0) rd.fail("reduction.n_modes", r->get("n_modes"), "must not be negative");
    b.reduction.n_modes = static_cast<int>(nm);
    b.reduction.max_frequency_hz = rd.number(*r, "reduction", "max_frequency_hz", false, 0.0);
    if (b.reduction.max_frequency_hz < 0.0) rd.fail("reduction.max_frequency_hz", r->get("max_frequency_hz"), "must not be negative");
    b.reduction.static_correction = rd.boolean(*r, "reduction", "static_correction", false);
  }
  return b;
}

}  // namespace

BuildingError::BuildingError(std::string file, std::string key, int line, const std::string& what)
    : hil::InputError(format_error(file, key, line, what)), file_(std::move(file)), key_(std::move(key)), line_(line) {}

Building parse_building_string(const std::string& toml_text, const std::string& origin) {
  toml::table root;
  try {
    root = parse_toml(toml_text, origin);
  } catch (const TomlSyntaxError& e) {
    throw BuildingError(origin, "", e.line(), std::string("TOML syntax error: ") + e.what());
  }
  return parse_table(root, origin);
}

Building parse_building_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BuildingError(path, "", 0, "cannot read the building file; check the path");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw BuildingError(path, "", 0, "cannot read the building file (I/O error)");
  return parse_building_string(text.str(), path);
}

double total_mass_kg(const Building& b) {
  double m = 0.0;
  for (const Element& e : b.elements) {
    const double L = (b.nodes[e.node_b] - b.nodes[e.node_a]).norm();
    m += b.materials[e.material].density_kg_m3 * b.sections[e.section].A_m2 * L;
  }
  return m;
}

ElementSubsetMatrices assemble_element_subset(const Building& building, const PhModel& model,
                                              const std::function<bool(const Element&)>& include) {
  const int n = model.n_dof();
  ElementSubsetMatrices out;
  out.M = Eigen::MatrixXd::Zero(n, n);
  out.K = Eigen::MatrixXd::Zero(n, n);
  for (const Element& e : building.elements) {
    if (!include(e)) continue;
    const Eigen::Vector3d& xa = building.nodes[static_cast<std::size_t>(e.node_a)];
    const Eigen::Vector3d& xb = building.nodes[static_cast<std::size_t>(e.node_b)];
    const Material& mat = building.materials[static_cast<std::size_t>(e.material)];
    const Section& sec = building.sections[static_cast<std::size_t>(e.section)];
    fem::ElementMatrices em;
    std::vector<int> map;
    const int per_node = e.type == ElementType::kBeam ? 6 : 3;
    if (e.type == ElementType::kBeam)
      em = fem::beam_global(xa, xb, e.orientation, mat.E_Pa, mat.G_Pa, mat.density_kg_m3, sec.A_m2, sec.Iy_m4,
                            sec.Iz_m4, sec.It_m4);
    else
      em = fem::link_global(xa, xb, mat.E_Pa, mat.density_kg_m3, sec.A_m2);
    for (int nd : {e.node_a, e.node_b})
      for (int c = 0; c < per_node; ++c) map.push_back(dof_index(model, nd, c));
    for (std::size_t i = 0; i < map.size(); ++i) {
      if (map[i] < 0) continue;
      for (std::size_t j = 0; j < map.size(); ++j) {
        if (map[j] < 0) continue;
        out.M(map[i], map[j]) += em.M(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
        out.K(map[i], map[j]) += em.K(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
      }
    }
    ++out.elements;
  }
  return out;
}

PhModel assemble_model(const Building& b) {
  const int n_nodes = static_cast<int>(b.nodes.size());
  // Which components exist at each node: translations where any element attaches, rotations where a beam does.
  std::vector<std::array<bool, 6>> present(static_cast<std::size_t>(n_nodes), std::array<bool, 6>{});
  for (const Element& e : b.elements)
    for (int nd : {e.node_a, e.node_b})
      for (int c = 0; c < 6; ++c)
        if (c < 3 || e.type == ElementType::kBeam) present[static_cast<std::size_t>(nd)][static_cast<std::size_t>(c)] = true;
  for (const Support& s : b.supports)
    for (int c = 0; c < 6; ++c)
      if (s.fixed[static_cast<std::size_t>(c)]) present[static_cast<std::size_t>(s.node)][static_cast<std::size_t>(c)] = false;

  std::vector<std::array<int, 6>> index(static_cast<std::size_t>(n_nodes));
  std::vector<DofLabel> dofs;
  for (int nd = 0; nd < n_nodes; ++nd)
    for (int c = 0; c < 6; ++c) {
      if (present[static_cast<std::size_t>(nd)][static_cast<std::size_t>(c)]) {
        index[static_cast<std::size_t>(nd)][static_cast<std::size_t>(c)] = static_cast<int>(dofs.size());
        dofs.push_back({nd, c});
      } else {
        index[static_cast<std::size_t>(nd)][static_cast<std::size_t>(c)] = -1;
      }
    }
  const int n = static_cast<int>(dofs.size());
  if (n == 0) throw BuildingError(b.source_path, "support", 0, "every DOF is fixed; the model would be empty");

  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n), K = Eigen::MatrixXd::Zero(n, n);
  for (const Element& e : b.elements) {
    const Material& mat = b.materials[static_cast<std::size_t>(e.material)];
    const Section& sec = b.sections[static_cast<std::size_t>(e.section)];
    const Eigen::Vector3d& xa = b.nodes[static_cast<std::size_t>(e.node_a)];
    const Eigen::Vector3d& xb = b.nodes[static_cast<std::size_t>(e.node_b)];
    fem::ElementMatrices em;
    std::vector<int> map;
    if (e.type == ElementType::kBeam) {
      em = fem::beam_global(xa, xb, e.orientation, mat.E_Pa, mat.G_Pa, mat.density_kg_m3, sec.A_m2, sec.Iy_m4, sec.Iz_m4,
                            sec.It_m4);
      for (int nd : {e.node_a, e.node_b})
        for (int c = 0; c < 6; ++c) map.push_back(index[static_cast<std::size_t>(nd)][static_cast<std::size_t>(c)]);
    } else {
      em = fem::link_global(xa, xb, mat.E_Pa, mat.density_kg_m3, sec.A_m2);
      for (int nd : {e.node_a, e.node_b})
        for (int c = 0; c < 3; ++c) map.push_back(index[static_cast<std::size_t>(nd)][static_cast<std::size_t>(c)]);
    }
    for (std::size_t i = 0; i < map.size(); ++i) {
      if (map[i] < 0) continue;
      for (std::size_t j = 0; j < map.size(); ++j) {
        if (map[j] < 0) continue;
        M(map[i], map[j]) += em.M(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
        K(map[i], map[j]) += em.K(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j));
      }
    }
  }
  M = 0.5 * (M + M.transpose());
  K = 0.5 * (K + K.transpose());
  const Eigen::MatrixXd D = b.rayleigh_alpha_per_s * M + b.rayleigh_beta_s * K;

  // Actuators act along their hosting element a -> b: +e at b, -e at a.
  auto elongation_row = [&](const Element& e) {
    Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(n);
    const Eigen::Vector3d d = b.nodes[static_cast<std::size_t>(e.node_b)] - b.nodes[static_cast<std::size_t>(e.node_a)];
    const Eigen::Vector3d u = d.normalized();
    for (int c = 0; c < 3; ++c) {
      const int ia = index[static_cast<std::size_t>(e.node_a)][static_cast<std::size_t>(c)];
      const int ib = index[static_cast<std::size_t>(e.node_b)][static_cast<std::size_t>(c)];
      if (ia >= 0) row(ia) -= u(c);
      if (ib >= 0) row(ib) += u(c);
    }
    return row;
  };
  const int m = static_cast<int>(b.actuators.size());
  Eigen::MatrixXd Fu = Eigen::MatrixXd::Zero(n, m);
  for (int j = 0; j < m; ++j) Fu.col(j) = elongation_row(b.elements[static_cast<std::size_t>(b.actuators[static_cast<std::size_t>(j)].element)]).transpose();

  // Every free DOF needs inertia: a node that only links attach to, all along one line, has none across it.
  const double m_scale = M.diagonal().cwiseAbs().maxCoeff();
  for (int k = 0; k < n; ++k)
    if (!(M(k, k) > kMinRelativeDiagonalMass * m_scale)) {
      const DofLabel& d = dofs[static_cast<std::size_t>(k)];
      throw BuildingError(b.source_path, "element", 0,
                          std::string("DOF ") + kComponentNames[d.component] + " of node " +
                              std::to_string(b.node_ids[static_cast<std::size_t>(d.node)]) +
                              " has no mass (only links attach to the node and none of them has a component "
                              "along it); add a support for it or a beam or link that moves it");
    }
  PhModel model;
  try {
    model = make_ph_model(M, D, K, Fu);
  } catch (const std::invalid_argument& ex) {
    throw BuildingError(b.source_path, "element", 0,
                        std::string("the assembled matrices are not admissible (") + ex.what() +
                            "); every free DOF needs mass: check for nodes only links attach to in one direction");
  }
  model.name = b.name;
  model.dofs = dofs;
  model.nodes = b.nodes;
  model.mass_kg = total_mass_kg(b);
  model.u_max.resize(m);
  for (int j = 0; j < m; ++j) {
    const ActuatorSpec& a = b.actuators[static_cast<std::size_t>(j)];
    const Element& e = b.elements[static_cast<std::size_t>(a.element)];
    model.u_max(j) = a.force_max_N;
    model.actuators.push_back({a.name, a.element, e.node_a, e.node_b, a.force_max_N, a.can_interface, a.can_node_id});
  }

  // Sensors: rows of C over x = (p, q). Velocities are M^-1 p, the top-left block of Q.
  const Eigen::MatrixXd& Minv = model.Q.topLeftCorner(n, n);
  const int s = static_cast<int>(b.sensors.size());
  model.C = Eigen::MatrixXd::Zero(s, 2 * n);
  for (int i = 0; i < s; ++i) {
    const SensorSpec& sp = b.sensors[static_cast<std::size_t>(i)];
    const std::string key = "sensor[" + std::to_string(i) + "]";
    Eigen::RowVectorXd q_row = Eigen::RowVectorXd::Zero(n);
    bool on_velocity = false;
    switch (sp.kind) {
      case SensorKind::kStroke:
      case SensorKind::kStrokeRate:
        q_row = Fu.col(sp.actuator).transpose();
        on_velocity = sp.kind == SensorKind::kStrokeRate;
        break;
      case SensorKind::kDisplacement:
      case SensorKind::kVelocity: {
        const int k = index[static_cast<std::size_t>(sp.node)][static_cast<std::size_t>(sp.component)];
        if (k < 0)
          throw BuildingError(b.source_path, key, sp.line,
                              "sensor '" + sp.name + "' measures " + kComponentNames[sp.component] + " of node " +
                                  std::to_string(b.node_ids[static_cast<std::size_t>(sp.node)]) +
                                  ", which is fixed or absent; move it to a free DOF");
        q_row(k) = 1.0;
        on_velocity = sp.kind == SensorKind::kVelocity;
        break;
      }
      case SensorKind::kStrain: {
        const Element& e = b.elements[static_cast<std::size_t>(sp.element)];
        const double L = (b.nodes[static_cast<std::size_t>(e.node_b)] - b.nodes[static_cast<std::size_t>(e.node_a)]).norm();
        q_row = elongation_row(e) / L;
        break;
      }
    }
    if (on_velocity) model.C.block(i, 0, 1, n) = q_row * Minv;
    else model.C.block(i, n, 1, n) = q_row;
    SensorInfo info;
    info.name = sp.name;
    info.kind = sp.kind;
    info.noise_std = sp.noise_std;
    info.actuator = sp.actuator;
    info.node = sp.node;
    info.component = sp.component;
    info.element = sp.element;
    model.sensors.push_back(info);
  }

  // Initial condition.
  switch (b.initial.kind) {
    case InitialCondition::Kind::kRest:
      break;
    case InitialCondition::Kind::kStaticLoad:
      try {
        model.x0 = static_deflection_state(model, nodal_load_vector(model, b.initial.loads));
      } catch (const BuildingError& e) {
        throw BuildingError(b.source_path, "initial_condition", b.initial.line,
                            "cannot apply the static load: K is singular (the structure is a mechanism or not "
                            "supported enough); add supports or elements, or use kind = \"state\" or \"rest\"");
      }
      break;
    case InitialCondition::Kind::kState:
      if (b.initial.q_m.size() != n)
        throw BuildingError(b.source_path, "initial_condition.q_m", b.initial.line,
                            "has " + std::to_string(b.initial.q_m.size()) + " entries but the model has " +
                                std::to_string(n) + " DOFs (see docs/building-format.md, \"The model\", for the DOF order)");
      model.x0.head(n) = M * b.initial.qdot_m_s;
      model.x0.tail(n) = b.initial.q_m;
      break;
  }
  return model;
}

PhModel load_model(const std::string& path) { return assemble_model(parse_building_file(path)); }

int dof_index(const PhModel& model, int node, int component) {
  for (std::size_t i = 0; i < model.dofs.size(); ++i)
    if (model.dofs[i].node == node && model.dofs[i].component == component) return static_cast<int>(i);
  return -1;
}

std::vector<int> dofs_at_level(const PhModel& model, double z_m, double tolerance_m) {
  std::vector<int> out;
  for (std::size_t i = 0; i < model.dofs.size(); ++i) {
    const int nd = model.dofs[i].node;
    if (nd >= 0 && nd < static_cast<int>(model.nodes.size()) &&
        std::abs(model.nodes[static_cast<std::size_t>(nd)].z() - z_m) <= tolerance_m)
      out.push_back(static_cast<int>(i));
  }
  return out;
}

std::vector<int> dofs_at_top_level(const PhModel& model, double tolerance_m) {
  if (model.nodes.empty() || model.dofs.empty()) return {};
  double z_top = -std::numeric_limits<double>::infinity();
  for (const DofLabel& d : model.dofs) z_top = std::max(z_top, model.nodes[static_cast<std::size_t>(d.node)].z());
  return dofs_at_level(model, z_top, tolerance_m);
}

Eigen::VectorXd nodal_load_vector(const PhModel& model, const std::vector<NodalLoad>& loads) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(model.n_dof());
  for (const NodalLoad& l : loads)
    for (int c = 0; c < 6; ++c) {
      const int k = dof_index(model, l.node, c);
      if (k >= 0) f(k) += l.load(c);
    }
  return f;
}

Eigen::VectorXd static_deflection_state(const PhModel& model, const Eigen::VectorXd& f_N) {
  const int n = model.n_dof();
  if (f_N.size() != n) throw std::invalid_argument("static_deflection_state: load vector has the wrong size");
  Eigen::LLT<Eigen::MatrixXd> llt(model.K);
  if (llt.info() != Eigen::Success)
    throw BuildingError(model.name, "support", 0,
                        "K is singular: the structure is a mechanism or not supported enough to carry a static "
                        "load; add supports or elements, or use initial_condition kind = \"state\"");
  Eigen::VectorXd x = Eigen::VectorXd::Zero(2 * n);
  x.tail(n) = llt.solve(f_N);
  return x;
}

const char* component_name(int component) {
  return component >= 0 && component < 6 ? kComponentNames[component] : "?";
}

const char* sensor_kind_name(SensorKind kind) {
  switch (kind) {
    case SensorKind::kStroke: return "stroke";
    case SensorKind::kStrokeRate: return "stroke_rate";
    case SensorKind::kDisplacement: return "displacement";
    case SensorKind::kVelocity: return "velocity";
    case SensorKind::kStrain: return "strain";
  }
  return "?";
}

}  // namespace hil::model
