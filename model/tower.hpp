#pragma once
// Towers by parameter: a building file (TOML, docs/building-format.md) for a tower of n storeys made of the
// paper tower's module (docs/paper-6storey.md): square-tube columns at every grid node, floor bars and plan
// diagonals at every level above the ground, and on every facade bay an X of two diagonals spanning one
// module (3 storeys by default), with the paper's materials, sections, supports, damping, default sensor set,
// wind deflection and reduction. `hil-model tower` writes it (model/hil_model_main.cpp).
//
//   hil::model::TowerOptions o;  o.storeys = 24;
//   const std::string toml = hil::model::generate_tower_toml(o);   // parse_building_string(toml) checks it
//
// With the defaults and storeys = 6 the nodes, elements, actuators, sensors and initial load come out in the
// order and with the values of deploy/buildings/paper-6storey.toml, so the assembled matrices are the same
// (tests/model/tower_test.cpp); only the CAN assignment differs (the paper file puts all 28 cylinders on one
// bus, 72 % load at 100 Hz; see cylinders_per_interface).
//
// Generalisation (what n, bays and the partial top module mean):
//   - nodes, level by level (level 0 = ground, z = storey_height_m * level); within a level first the
//     perimeter counter-clockwise from (0, 0) (for one bay: the paper's (0,0), (X,0), (X,Y), (0,Y)), then
//     the interior grid nodes row by row. Ids 1.. in that order; ground nodes ux, uy, uz, rz fixed.
//   - modules of module_storeys storeys from the ground; when storeys is not a multiple, the top module is
//     shorter and its facade diagonals span what is left. Per module, as the paper orders them: the columns
//     (each storey, each node), the floor bars of its upper levels (perimeter ring, then interior grid
//     lines), the plan diagonals (two per bay and level), the facade diagonals (per perimeter bay: bottom of
//     one end to the top of the other, and back).
//   - actuators (layout): kPaper = the columns of the bottom module's storeys and every facade diagonal (the
//     paper's 28 for six storeys), kDiagonals = the facade diagonals only, kAll = every column and every
//     facade diagonal; in element order, named A01.. (more digits when needed).
//   - sensors: per actuator its stroke and stroke rate; optical ux, uy of the (0, 0) corner at every even
//     level and at the roof, and of the far corner (X, Y) at the roof; strain of the four corner columns in
//     the first storey of every module (paper: nodes 9, 17, 25, 27; elements 1-4, 39-42).
//   - initial state: the static deflection under (i / n) wind_top_N in +x at every node of the x = 0 face of
//     every level i = 1..n (paper: nodes 4i+1 and 4i+4).
//   - CAN: the cylinders in actuator order in consecutive groups over ceil(m / cylinders_per_interface)
//     interfaces named can_interface_prefix + 0, 1, ..., as equal in size as possible; node ids 1.. per
//     interface.

#include <string>

#include "idl/registry.hpp"

namespace hil::model {

enum class TowerActuatorLayout { kPaper, kDiagonals, kAll };

// "paper", "diagonals", "all"; and back (throws TowerError for an unknown name, listing the known ones).
const char* tower_layout_name(TowerActuatorLayout layout);
TowerActuatorLayout tower_layout_from_name(const std::string& name);

// Bad tower options (exit code 2 when it reaches a main: an input error, idl/registry.hpp).
class TowerError : public hil::InputError {
 public:
  using hil::InputError::InputError;
};

// At most this many cylinders per CAN interface keeps every bus at or below about 50 % load at 100 Hz and
// 1 Mbit/s (per period one RPDO1 per cylinder, one SYNC, one TPDO1 per cylinder, plus 10 Hz heartbeats:
// docs/actuator_gw.md, "Bus load"): 19 cylinders are 49.4 %, 20 would be 52.0 %. tests/model/tower_can_test.cpp
// measures it with actuator_gw's own bus-load count (its Gateway against simulated cylinder nodes).
inline constexpr int kTowerCylindersPerInterface = 19;

struct TowerOptions {
  int storeys = 6;                  // n >= 1
  int module_storeys = 3;           // storeys one facade diagonal spans (>= 1)
  double storey_height_m = 3.0;
  double plan_x_m = 4.75;           // plan size (outer dimensions)
  double plan_y_m = 4.75;
  int bays_x = 1;                   // bays along x and y (columns at every grid node)
  int bays_y = 1;
  TowerActuatorLayout layout = TowerActuatorLayout::kPaper;
  double force_max_N = 100e3;       // every cylinder's force limit
  int cylinders_per_interface = kTowerCylindersPerInterface;  // 1..127
  std::string can_interface_prefix = "vcan";
  double wind_top_N = 100e3;        // static load at the top level (see above)
  std::string name;                 // building name; empty: "tower-<n>"
  std::string command_line;         // recorded in the file's header comment (how it was made); may be empty
};

// What a tower of these options holds, without generating it.
struct TowerSize {
  int nodes = 0, elements = 0, dofs = 0, actuators = 0, sensors = 0, interfaces = 0;
};
// Both throw TowerError naming the option and what is allowed when an option is out of range.
TowerSize tower_size(const TowerOptions& options);
std::string generate_tower_toml(const TowerOptions& options);

}  // namespace hil::model
