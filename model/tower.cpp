#include "model/tower.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

namespace hil::model {

namespace {

// The paper tower's data (docs/paper-6storey.md, "Material and sections"; deploy/buildings/make_paper_6storey.py).
constexpr double kNoiseStroke_m = 2e-6;
constexpr double kNoiseStrokeRate_m_s = 2e-5;
constexpr double kNoiseOptical_m = 1e-4;
constexpr double kNoiseStrain = 1e-6;
constexpr int kMaxCanNodeId = 127;

// Shortest round-trip text of a double, always with a decimal point or exponent (a TOML float).
std::string fnum(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, r.ptr);
  if (s.find_first_of(".eEni") == std::string::npos) s += ".0";
  return s;
}

struct Element {
  const char* type;
  int a, b;  // node ids
  const char* material;
  const char* section;
  const char* group;
};

class Tower {
 public:
  explicit Tower(const TowerOptions& o) : o_(o) {
    check();
    ring_ = 2 * (o.bays_x + o.bays_y);
    per_level_ = (o.bays_x + 1) * (o.bays_y + 1);
    build_grid();
    build_elements();
    build_actuators();
  }

  TowerSize size() const {
    TowerSize s;
    s.nodes = per_level_ * (o_.storeys + 1);
    s.elements = static_cast<int>(elements_.size());
    s.dofs = 2 * per_level_ + 6 * per_level_ * o_.storeys;  // ground: rx, ry free
    s.actuators = static_cast<int>(actuated_.size());
    s.sensors = 2 * s.actuators + 2 * static_cast<int>(optical_levels().size() + 1) + 4 * modules();
    s.interfaces = interfaces();
    return s;
  }

  std::string toml() const;

 private:
  void fail(const std::string& what) const { throw TowerError("tower: " + what); }
  void check() const {
    if (o_.storeys < 1) fail("storeys must be at least 1 (got " + std::to_string(o_.storeys) + ")");
    if (o_.module_storeys < 1)
      fail("module storeys must be at least 1 (got " + std::to_string(o_.module_storeys) + ")");
    if (!(o_.storey_height_m > 0) || !std::isfinite(o_.storey_height_m)) fail("storey height must be > 0 m");
    if (!(o_.plan_x_m > 0) || !(o_.plan_y_m > 0) || !std::isfinite(o_.plan_x_m) || !std::isfinite(o_.plan_y_m))
      fail("plan size must be > 0 m in x and y");
    if (o_.bays_x < 1 || o_.bays_y < 1) fail("bays must be at least 1 in x and y");
    if (!(o_.force_max_N > 0) || !std::isfinite(o_.force_max_N)) fail("cylinder force limit must be > 0 N");
    if (o_.cylinders_per_interface < 1 || o_.cylinders_per_interface > kMaxCanNodeId)
      fail("cylinders per interface must be 1.." + std::to_string(kMaxCanNodeId) + " (CANopen node ids; got " +
           std::to_string(o_.cylinders_per_interface) + ")");
    if (o_.can_interface_prefix.empty()) fail("CAN interface prefix must not be empty");
    if (!std::isfinite(o_.wind_top_N)) fail("wind load must be finite");
    if (static_cast<long long>(o_.storeys) * (o_.bays_x + 1) * (o_.bays_y + 1) > 200000)
      fail("too many nodes (storeys x grid nodes per level above 200000)");
  }

  int modules() const { return (o_.storeys + o_.module_storeys - 1) / o_.module_storeys; }
  int node_id(int level, int index) const { return level * per_level_ + index + 1; }
  // Index within a level of grid point (i, j), 0 <= i <= bays_x, 0 <= j <= bays_y.
  int grid_index(int i, int j) const { return index_of_[static_cast<size_t>(j * (o_.bays_x + 1) + i)]; }

  void build_grid() {
    const int bx = o_.bays_x, by = o_.bays_y;
    std::vector<std::pair<int, int>> order;
    for (int i = 0; i < bx; ++i) order.emplace_back(i, 0);
    for (int j = 0; j < by; ++j) order.emplace_back(bx, j);
    for (int i = bx; i > 0; --i) order.emplace_back(i, by);
    for (int j = by; j > 0; --j) order.emplace_back(0, j);
    for (int j = 1; j < by; ++j)
      for (int i = 1; i < bx; ++i) order.emplace_back(i, j);
    index_of_.assign(static_cast<size_t>(per_level_), -1);
    for (size_t k = 0; k < order.size(); ++k) {
      const auto [i, j] = order[k];
      index_of_[static_cast<size_t>(j * (bx + 1) + i)] = static_cast<int>(k);
      xy_.emplace_back(o_.plan_x_m * i / bx, o_.plan_y_m * j / by);
    }
  }

  void build_elements() {
    const int bx = o_.bays_x, by = o_.bays_y;
    for (int m = 0; m < modules(); ++m) {
      const int l0 = m * o_.module_storeys, l1 = std::min(o_.storeys, l0 + o_.module_storeys);
      module_first_column_.push_back(static_cast<int>(elements_.size()));
      for (int l = l0; l < l1; ++l)
        for (int k = 0; k < per_level_; ++k)
          add({"beam", node_id(l, k), node_id(l + 1, k), "steel", "column", "column"});
      for (int l = l0 + 1; l <= l1; ++l) {
        for (int k = 0; k < ring_; ++k)
          add({"link", node_id(l, k), node_id(l, (k + 1) % ring_), "steel", "floor_bar", "floor_bar"});
        for (int j = 1; j < by; ++j)
          for (int i = 0; i < bx; ++i)
            add({"link", node_id(l, grid_index(i, j)), node_id(l, grid_index(i + 1, j)), "steel", "floor_bar",
                 "floor_bar"});
        for (int i = 1; i < bx; ++i)
          for (int j = 0; j < by; ++j)
            add({"link", node_id(l, grid_index(i, j)), node_id(l, grid_index(i, j + 1)), "steel", "floor_bar",
                 "floor_bar"});
      }
      for (int l = l0 + 1; l <= l1; ++l)
        for (int j = 0; j < by; ++j)
          for (int i = 0; i < bx; ++i) {
            add({"link", node_id(l, grid_index(i, j)), node_id(l, grid_index(i + 1, j + 1)), "steel_7900",
                 "plan_diagonal", "plan_diagonal"});
            add({"link", node_id(l, grid_index(i + 1, j)), node_id(l, grid_index(i, j + 1)), "steel_7900",
                 "plan_diagonal", "plan_diagonal"});
          }
      for (int k = 0; k < ring_; ++k) {
        const int a = k, b = (k + 1) % ring_;
        add({"link", node_id(l0, a), node_id(l1, b), "steel", "facade_diagonal", "facade_diagonal"});
        add({"link", node_id(l0, b), node_id(l1, a), "steel", "facade_diagonal", "facade_diagonal"});
      }
    }
  }
  void add(const Element& e) { elements_.push_back(e); }

  void build_actuators() {
    const int bottom_columns = std::min(o_.storeys, o_.module_storeys) * per_level_;
    for (size_t e = 0; e < elements_.size(); ++e) {
      const std::string group = elements_[e].group;
      const bool column = group == "column", diagonal = group == "facade_diagonal";
      bool on = false;
      switch (o_.layout) {
        case TowerActuatorLayout::kPaper: on = diagonal || (column && static_cast<int>(e) < bottom_columns); break;
        case TowerActuatorLayout::kDiagonals: on = diagonal; break;
        case TowerActuatorLayout::kAll: on = diagonal || column; break;
      }
      if (on) actuated_.push_back(static_cast<int>(e));
    }
  }

  int interfaces() const {
    const int m = static_cast<int>(actuated_.size());
    return std::max(1, (m + o_.cylinders_per_interface - 1) / o_.cylinders_per_interface);
  }

  // Levels whose (0, 0) corner carries an optical target: every even level, and the roof.
  std::vector<int> optical_levels() const {
    std::vector<int> levels;
    for (int l = 2; l <= o_.storeys; l += 2) levels.push_back(l);
    if (o_.storeys % 2 != 0) levels.push_back(o_.storeys);
    return levels;
  }

  TowerOptions o_;
  int ring_ = 4, per_level_ = 4;
  std::vector<int> index_of_;
  std::vector<std::pair<double, double>> xy_;
  std::vector<Element> elements_;
  std::vector<int> module_first_column_;
  std::vector<int> actuated_;  // element indices
};

std::string Tower::toml() const {
  const TowerSize sz = size();
  const std::string name = o_.name.empty() ? "tower-" + std::to_string(o_.storeys) : o_.name;
  std::ostringstream w;
  w << "# A " << o_.storeys << "-storey tower of the paper's module (docs/paper-6storey.md), generated by\n";
  w << "#   " << (o_.command_line.empty() ? "hil::model::generate_tower_toml (model/tower.hpp)" : o_.command_line)
    << "\n";
  w << "# (model/tower.hpp; docs/building-format.md, \"Towers by parameter\"). Units SI. " << sz.nodes << " nodes, "
    << sz.elements << " elements, " << sz.dofs << " DOFs, state dimension " << 2 * sz.dofs << ", " << sz.actuators
    << " actuators on " << sz.interfaces << " CAN interface" << (sz.interfaces > 1 ? "s" : "") << ".\n\n";
  w << "# Top-level arrays and inline tables come first: after a [table] header every key belongs to that table.\n";
  w << "building = { name = \"" << name << "\", description = \"" << o_.storeys << "-storey tower, "
    << o_.bays_x << " x " << o_.bays_y << " bays of " << fnum(o_.plan_x_m) << " x " << fnum(o_.plan_y_m)
    << " m, modules of " << o_.module_storeys << " storeys, " << sz.actuators << " actuators ("
    << tower_layout_name(o_.layout) << " layout)\" }\n";
  w << "damping = { rayleigh_alpha_per_s = 0.05, rayleigh_beta_s = 0.005 }  # D = alpha M + beta K\n\n";
  w << "material = [\n"
       "  { name = \"steel\", E_Pa = 210e9, poisson = 0.3, density_kg_m3 = 7850.0 },\n"
       "  { name = \"steel_7900\", E_Pa = 210e9, poisson = 0.3, density_kg_m3 = 7900.0 },  # plan diagonals\n"
       "]\n\n";
  w << "section = [\n"
       "  # square tube 0.300 x 0.010: Iy = Iz = (w^4 - (w-2t)^4)/12, It = w (w-t)^3 as ph_fem writes it\n"
       "  { name = \"column\", A_m2 = 0.0116, Iy_m4 = 1.62787e-4, Iz_m4 = 1.62787e-4, It_m4 = 7.3167e-3 },\n"
       "  { name = \"floor_bar\", A_m2 = 9.728e-3 },        # two rectangular tubes 0.200 x 0.120 x 0.008\n"
       "  { name = \"plan_diagonal\", A_m2 = 6.0e-4 },      # flat bar 0.010 x 0.060\n"
       "  { name = \"facade_diagonal\", A_m2 = 1.8e-3 },    # flat bar 0.012 x 0.150\n"
       "]\n\n";
  w << "# level by level (z = " << fnum(o_.storey_height_m)
    << " m per level); per level the perimeter counter-clockwise from (0, 0), then the interior\n";
  w << "node = [\n";
  for (int l = 0; l <= o_.storeys; ++l)
    for (int k = 0; k < per_level_; ++k)
      w << "  { id = " << node_id(l, k) << ", xyz_m = [" << fnum(xy_[static_cast<size_t>(k)].first) << ", "
        << fnum(xy_[static_cast<size_t>(k)].second) << ", " << fnum(o_.storey_height_m * l) << "] },\n";
  w << "]\n\n";
  w << "# ground nodes: ux, uy, uz and the rotation about the vertical axis fixed; rx, ry free\n";
  w << "support = [\n";
  for (int k = 0; k < per_level_; ++k)
    w << "  { node = " << node_id(0, k) << ", fixed = [\"ux\", \"uy\", \"uz\", \"rz\"] },\n";
  w << "]\n\n";
  w << "# per module: columns, floor bars, plan diagonals, facade diagonals spanning the module\n";
  w << "element = [\n";
  for (size_t e = 0; e < elements_.size(); ++e) {
    const auto it = std::find(module_first_column_.begin(), module_first_column_.end(), static_cast<int>(e));
    if (it != module_first_column_.end()) w << "  # module " << (it - module_first_column_.begin()) << "\n";
    const Element& x = elements_[e];
    w << "  { id = " << e + 1 << ", type = \"" << x.type << "\", nodes = [" << x.a << ", " << x.b
      << "], material = \"" << x.material << "\", section = \"" << x.section << "\", group = \"" << x.group
      << "\" },\n";
  }
  w << "]\n\n";
  const int m = static_cast<int>(actuated_.size());
  const int digits = std::max(2, static_cast<int>(std::to_string(m).size()));
  auto act_name = [&](int j) {
    std::string s = std::to_string(j + 1);
    return "A" + std::string(static_cast<size_t>(digits) - s.size(), '0') + s;
  };
  const int n_if = interfaces();
  w << "# " << tower_layout_name(o_.layout) << " layout: " << m << " cylinders of " << fnum(o_.force_max_N)
    << " N in " << n_if << " consecutive groups of at most " << o_.cylinders_per_interface
    << " per CAN interface (bus load at 100 Hz, 1 Mbit/s: model/tower.hpp)\n";
  w << "actuator = [\n";
  int j = 0;
  for (int g = 0; g < n_if; ++g) {
    const int count = m / n_if + (g < m % n_if ? 1 : 0);
    for (int id = 1; id <= count; ++id, ++j)
      w << "  { name = \"" << act_name(j) << "\", element = " << actuated_[static_cast<size_t>(j)] + 1
        << ", force_max_N = " << fnum(o_.force_max_N) << ", can_interface = \"" << o_.can_interface_prefix << g
        << "\", can_node_id = " << id << " },\n";
  }
  w << "]\n\n";
  w << "# Default sensor set (docs/building-format.md, \"Default sensor set\"): stroke and stroke rate per actuator,\n"
       "# optical ux, uy of the (0, 0) corner at every even level and the roof and of the far corner at the roof,\n"
       "# strain of the corner columns in the first storey of every module.\n";
  w << "sensor = [\n";
  for (int a = 0; a < m; ++a)
    w << "  { name = \"stroke_" << act_name(a) << "\", kind = \"stroke\", actuator = \"" << act_name(a)
      << "\", noise_std = " << fnum(kNoiseStroke_m) << " },\n";
  for (int a = 0; a < m; ++a)
    w << "  { name = \"stroke_rate_" << act_name(a) << "\", kind = \"stroke_rate\", actuator = \"" << act_name(a)
      << "\", noise_std = " << fnum(kNoiseStrokeRate_m_s) << " },\n";
  std::vector<int> optical;
  for (int l : optical_levels()) optical.push_back(node_id(l, 0));
  optical.push_back(node_id(o_.storeys, grid_index(o_.bays_x, o_.bays_y)));
  for (int node : optical)
    for (const char* c : {"ux", "uy"})
      w << "  { name = \"optical_n" << node << "_" << c << "\", kind = \"displacement\", node = " << node
        << ", component = \"" << c << "\", noise_std = " << fnum(kNoiseOptical_m) << " },\n";
  const int corners[4] = {grid_index(0, 0), grid_index(o_.bays_x, 0), grid_index(o_.bays_x, o_.bays_y),
                          grid_index(0, o_.bays_y)};
  for (int first : module_first_column_)
    for (int c : corners)
      w << "  { name = \"strain_e" << first + c + 1 << "\", kind = \"strain\", element = " << first + c + 1
        << ", noise_std = " << fnum(kNoiseStrain) << " },\n";
  w << "]\n\n";
  w << "# a previous displacement by wind: static deflection under (i/" << o_.storeys << ") " << fnum(o_.wind_top_N)
    << " N in +x at the x = 0 face of every level i\n";
  w << "[initial_condition]\n";
  w << "kind = \"static_load\"\n";
  w << "load = [\n";
  for (int l = 1; l <= o_.storeys; ++l) {
    const double f = o_.wind_top_N * l / o_.storeys;
    for (int k = 0; k < per_level_; ++k)
      if (xy_[static_cast<size_t>(k)].first == 0.0)
        w << "  { node = " << node_id(l, k) << ", force_N = [" << fnum(f) << ", 0.0, 0.0] },\n";
  }
  w << "]\n\n";
  w << "# default reduced model (hil-model info reports its size): the modes up to 30 Hz plus the static correction\n";
  w << "[reduction]\n";
  w << "max_frequency_hz = 30.0\n";
  w << "static_correction = true\n";
  return w.str();
}

}  // namespace

const char* tower_layout_name(TowerActuatorLayout layout) {
  switch (layout) {
    case TowerActuatorLayout::kPaper: return "paper";
    case TowerActuatorLayout::kDiagonals: return "diagonals";
    case TowerActuatorLayout::kAll: return "all";
  }
  return "?";
}

TowerActuatorLayout tower_layout_from_name(const std::string& name) {
  for (auto l : {TowerActuatorLayout::kPaper, TowerActuatorLayout::kDiagonals, TowerActuatorLayout::kAll})
    if (name == tower_layout_name(l)) return l;
  throw TowerError("tower: unknown actuator layout '" + name + "' (known: paper, diagonals, all)");
}

TowerSize tower_size(const TowerOptions& options) { return Tower(options).size(); }

std::string generate_tower_toml(const TowerOptions& options) { return Tower(options).toml(); }

}  // namespace hil::model
