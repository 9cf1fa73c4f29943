// hil-model: building file (TOML) or MAT model -> model summary, and MAT export.
//
//   hil-model info BUILDING [--json] [--modes r] [--max-frequency-hz f] [--static-correction]
//   hil-model export BUILDING OUT.mat
//   hil-model tower --storeys N [--bays-x B] [--layout paper|diagonals|all] [--cylinders-per-interface K] ...
//                   [-o OUT.toml]
//
// BUILDING may also be given as --building FILE, the name every process uses for it.
// BUILDING is a building file (*.toml, docs/building-format.md) or a MAT model (*.mat, model/mat_io.hpp). `info`
// prints DOFs, state dimension, actuators, sensors, total mass, the lowest ten natural frequencies, the
// initial energy and the size of the reduced model (the file's [reduction] options unless overridden);
// with --json its last line is one JSON object with these figures. `tower` writes the building file of a
// tower of N storeys of the paper's module (model/tower.hpp) to OUT or stdout; the file is parsed and
// assembled before it is written, so what it writes always loads.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <string>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "model/building.hpp"
#include "model/mat_io.hpp"
#include "model/reduction.hpp"
#include "model/tower.hpp"

namespace {

using hil::model::PhModel;

constexpr int kReportedFrequencies = 10;

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// A figure to 10 significant digits, as the text lines print it ("%.10g").
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char b[32];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

// The same figure in the JSON line (NaN and infinities: null).
double json_num(double v) { return hil::json::significant(v, 10); }

struct Loaded {
  PhModel model;
  hil::model::ReductionOptions reduction;
  int n_nodes = -1;     // -1: not known (MAT model)
  int n_elements = -1;
};

Loaded load(const std::string& path) {
  Loaded l;
  if (ends_with(path, ".mat")) {
    l.model = hil::model::load_mat_model(path);
  } else {
    const hil::model::Building b = hil::model::parse_building_file(path);
    l.model = hil::model::assemble_model(b);
    l.reduction = b.reduction;
    l.n_nodes = static_cast<int>(b.nodes.size());
    l.n_elements = static_cast<int>(b.elements.size());
  }
  return l;
}

int run_info(const std::string& path, bool json, int modes, double max_f_hz, bool static_correction) {
  Loaded l = load(path);
  const PhModel& m = l.model;
  if (modes >= 0) l.reduction.n_modes = modes;
  if (max_f_hz >= 0.0) l.reduction.max_frequency_hz = max_f_hz;
  if (static_correction) l.reduction.static_correction = true;

  const bool second_order = m.M.size() > 0;
  Eigen::VectorXd f_hz;
  int reduced_order = -1, reduced_modes = -1, reduced_static = -1;
  double reduced_energy = 0.0;
  if (second_order) {
    f_hz = hil::model::natural_frequencies_hz(m, kReportedFrequencies);
    const hil::model::ReducedModel red = hil::model::reduce_modal(m, l.reduction);
    reduced_order = red.order();
    reduced_modes = red.n_modes;
    reduced_static = red.n_static;
    reduced_energy = hil::model::hamiltonian(red.model, red.model.x0);
  }
  const double H0 = hil::model::hamiltonian(m, m.x0);
  std::map<std::string, int> kinds;
  for (const auto& s : m.sensors) ++kinds[hil::model::sensor_kind_name(s.kind)];

  std::cout << "model            " << m.name << " (" << path << ")\n";
  if (l.n_nodes >= 0) std::cout << "nodes, elements  " << l.n_nodes << ", " << l.n_elements << "\n";
  std::cout << "DOFs             " << m.n_dof() << "\n";
  std::cout << "state dimension  " << m.n_state() << "\n";
  std::cout << "actuators        " << m.n_inputs();
  if (m.n_inputs() > 0) std::cout << " (max force " << m.u_max.minCoeff() << " .. " << m.u_max.maxCoeff() << " N)";
  std::cout << "\n";
  std::cout << "sensors          " << m.n_sensors();
  for (const auto& [k, c] : kinds) std::cout << (k == kinds.begin()->first ? " (" : ", ") << c << " " << k;
  std::cout << (kinds.empty() ? "" : ")") << "\n";
  std::cout << "total mass       " << m.mass_kg << " kg" << (m.mass_kg == 0.0 ? " (unknown)" : "") << "\n";
  std::cout << "frequencies (Hz)";
  for (Eigen::Index i = 0; i < f_hz.size(); ++i) std::cout << " " << num(f_hz(i));
  std::cout << (second_order ? "" : " (not available: model has no M, K)") << "\n";
  std::cout << "initial energy   " << num(H0) << " J\n";
  if (second_order) {
    std::cout << "reduced model    " << reduced_modes << " modes";
    if (l.reduction.max_frequency_hz > 0.0) std::cout << " (f <= " << l.reduction.max_frequency_hz << " Hz)";
    if (l.reduction.n_modes > 0) std::cout << " (at most " << l.reduction.n_modes << ")";
    std::cout << " + " << reduced_static << " static shapes -> state dimension " << reduced_order
              << ", initial energy " << num(reduced_energy) << " J\n";
  }
  if (json) {
    hil::Json j;
    j["model"] = m.name;
    j["n_dof"] = m.n_dof();
    j["n_state"] = m.n_state();
    j["n_actuators"] = m.n_inputs();
    j["n_sensors"] = m.n_sensors();
    j["n_nodes"] = l.n_nodes;
    j["n_elements"] = l.n_elements;
    j["mass_kg"] = json_num(m.mass_kg);
    j["eigenfrequencies_hz"] = hil::Json::array();
    for (Eigen::Index i = 0; i < f_hz.size(); ++i) j["eigenfrequencies_hz"].push_back(json_num(f_hz(i)));
    j["initial_energy_J"] = json_num(H0);
    j["reduced_order"] = reduced_order;
    j["reduced_n_modes"] = reduced_modes;
    j["reduced_n_static"] = reduced_static;
    j["reduced_initial_energy_J"] = json_num(reduced_energy);
    std::cout << hil::json::dump(j) << std::endl;
  }
  return 0;
}

// The command line as typed, for the generated file's header (argv[0] without its directory).
std::string command_line(int argc, char** argv) {
  std::string s = "hil-model";
  for (int i = 1; i < argc; ++i) s += std::string(" ") + argv[i];
  return s;
}

int run_tower(hil::model::TowerOptions options, const std::string& layout, const std::string& out) {
  options.layout = hil::model::tower_layout_from_name(layout);
  const std::string toml = hil::model::generate_tower_toml(options);
  // Validated like any building file before it is written (a generator bug must not leave a bad file).
  const hil::model::Building b = hil::model::parse_building_string(toml, out.empty() ? "<tower>" : out);
  const PhModel m = hil::model::assemble_model(b);
  if (out.empty()) {
    std::cout << toml;
    return 0;
  }
  std::ofstream f(out);
  if (!(f << toml) || !(f.flush())) throw std::runtime_error("cannot write " + out);
  std::cerr << "wrote " << out << " (" << b.nodes.size() << " nodes, " << b.elements.size() << " elements, "
            << m.n_dof() << " DOFs, " << m.n_inputs() << " actuators, " << m.n_sensors() << " sensors)\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hil-model: building model summary and export (docs/building-format.md)"};
  app.require_subcommand(1);
  std::string path, out;
  bool json = false, static_correction = false;
  int modes = -1;
  double max_f_hz = -1.0;
  CLI::App* info = app.add_subcommand("info", "print the model's figures (last line JSON with --json)");
  info->add_option("BUILDING,--building", path, "building file (.toml) or MAT model (.mat)")->required();
  info->add_flag("--json", json, "end with one JSON object");
  info->add_option("--modes", modes, "reduced model: keep at most this many modes (overrides the file)");
  info->add_option("--max-frequency-hz", max_f_hz, "reduced model: keep modes up to this frequency (overrides the file)");
  info->add_flag("--static-correction", static_correction, "reduced model: add the static correction shapes");
  CLI::App* exp = app.add_subcommand("export", "write the assembled model as a MAT file (M, K, D, F_u, J, R, Q, B, C, x0, u_max)");
  exp->add_option("BUILDING,--building", path, "building file (.toml) or MAT model (.mat)")->required();
  exp->add_option("OUT", out, "output MAT file")->required();
  hil::model::TowerOptions tower_options;
  tower_options.command_line = command_line(argc, argv);
  std::string layout = "paper";
  CLI::App* tower = app.add_subcommand("tower", "write the building file of an n-storey tower of the paper's module (model/tower.hpp)");
  tower->add_option("--storeys", tower_options.storeys, "number of storeys (>= 1)")->required();
  tower->add_option("--module-storeys", tower_options.module_storeys, "storeys per module (a facade diagonal spans one)")->capture_default_str();
  tower->add_option("--storey-height-m", tower_options.storey_height_m)->capture_default_str();
  tower->add_option("--plan-x-m", tower_options.plan_x_m, "plan size along x")->capture_default_str();
  tower->add_option("--plan-y-m", tower_options.plan_y_m, "plan size along y")->capture_default_str();
  tower->add_option("--bays-x", tower_options.bays_x, "bays along x")->capture_default_str();
  tower->add_option("--bays-y", tower_options.bays_y, "bays along y")->capture_default_str();
  tower->add_option("--layout", layout, "actuated elements: paper (bottom module's columns + facade diagonals), diagonals, all")->capture_default_str();
  tower->add_option("--force-max-n", tower_options.force_max_N, "cylinder force limit")->capture_default_str();
  tower->add_option("--cylinders-per-interface", tower_options.cylinders_per_interface,
                    "at most this many cylinders per CAN interface (default: <= 50 % bus load at 100 Hz)")->capture_default_str();
  tower->add_option("--can-prefix", tower_options.can_interface_prefix, "CAN interface names: prefix + 0, 1, ...")->capture_default_str();
  tower->add_option("--wind-top-n", tower_options.wind_top_N, "initial static wind load at the top level")->capture_default_str();
  tower->add_option("--name", tower_options.name, "building name (default tower-N)");
  tower->add_option("-o,--out", out, "output file (default: stdout)");
  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  try {
    if (info->parsed()) return run_info(path, json, modes, max_f_hz, static_correction);
    if (tower->parsed()) return run_tower(tower_options, layout, out);
    const PhModel m = load(path).model;
    hil::model::save_mat_model(m, out);
    std::cout << "wrote " << out << " (" << m.n_state() << " states, " << m.n_inputs() << " inputs)\n";
    return 0;
  } catch (const hil::InputError& e) {  // BuildingError, TowerError
    std::cerr << "hil-model: " << e.what() << "\n";
    return hil::exit_code::kUsage;
  } catch (const std::exception& e) {
    std::cerr << "hil-model: " << e.what() << "\n";
    return hil::exit_code::kFailure;
  }
}
