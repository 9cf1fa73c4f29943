// hil-ocp: the paper's open-loop optimal-control study and its theory checks.
//
//   hil-ocp paper --weight hamiltonian|top-storey | --all  [--building FILE] [--out DIR] [--json]
//                 [--top-variant dof-energy|state-block|translations|displacement|elements] [--top-scale C]
//   hil-ocp turnpike [--building FILE] [--out DIR] [--json]
//
// `paper` writes, per weight, table_<weight>.md / .csv (ours beside the paper's figures), the time series
// series_<weight>.csv, plots (PNG and SVG via gnuplot) and DIR/report.md. `turnpike` solves the pH problem
// for T = 1, 2, 4, 8 s and writes the integral of |x|^2 per horizon with a plot.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>

#include "idl/cli_parse.hpp"
#include "idl/json.hpp"
#include "model/building.hpp"
#include "mpc/paper_study.hpp"
#include "mpc/plots.hpp"

namespace {

namespace fs = std::filesystem;
using hil::mpc::PaperWeight;

void write_file(const fs::path& p, const std::string& text) {
  std::ofstream f(p);
  if (!f) throw std::runtime_error("hil-ocp: cannot write " + p.string() + " (check that the directory is writable)");
  f << text;
}

// The figures to 10 significant digits, as "%.10g" printed them before (idl/json.hpp).
double num(double v) { return hil::json::significant(v, 10); }

hil::Json case_json(const hil::mpc::StudyCase& c) {
  const auto& e = c.energy;
  hil::Json j;
  j["withdrawn_J"] = num(e.withdrawn_J);
  j["dissipated_J"] = num(e.dissipated_J);
  j["remaining_J"] = num(e.remaining_J);
  j["initial_J"] = num(e.initial_J);
  j["balance_residual_J"] = num(e.balance_residual_J);
  j["solve_s"] = num(c.solve_s);
  j["iterations"] = c.iterations;
  j["objective"] = num(c.objective);
  j["active_bounds"] = c.active_bounds;
  j["converged"] = c.converged;
  return j;
}

int run_paper(const std::string& building, const std::vector<std::string>& weights, const fs::path& out, bool json,
              const hil::mpc::PaperStudyOptions& options_in) {
  const hil::model::Building parsed = hil::model::parse_building_file(building);
  const hil::model::PhModel model = hil::model::assemble_model(parsed);
  hil::mpc::PaperStudyOptions options = options_in;
  if (options.top_storey_variant == "elements")
    options.top_storey_weight = hil::mpc::top_storey_element_weight(parsed, model, options.top_storey_scale);
  fs::create_directories(out);
  std::ostringstream report;
  hil::Json js = hil::Json::object();
  report << "# The paper's optimal-control study reproduced\n\n"
         << "Building: `" << building << "` (" << model.n_dof() << " DOFs, state dimension " << model.n_state()
         << ", " << model.n_inputs() << " actuators). Exact discrete energy account of the implicit midpoint rule: "
         << "initial = withdrawn + dissipated + remaining + residual.\n\n";
  for (const auto& w : weights) {
    const PaperWeight weight = w == "hamiltonian" ? PaperWeight::kHamiltonian : PaperWeight::kTopStorey;
    const auto study = hil::mpc::run_paper_study(model, weight, options);
    const std::string md = hil::mpc::study_markdown(study, weight);
    write_file(out / ("table_" + w + ".md"), md);
    write_file(out / ("table_" + w + ".csv"), hil::mpc::study_csv(study, weight));
    const auto plots = hil::mpc::write_study_plots(study, model, out);
    report << md << "\n";
    for (const auto& c : study.cases)
      if (!c.converged) report << "WARNING: case " << c.key << " did not converge (KKT residual " << c.kkt_residual << ")\n\n";
    for (const auto& p : plots) report << "![" << p << "](" << p << ")\n";
    report << "\n";
    std::cerr << md << "\n";
    hil::Json cases = hil::Json::object();
    for (const auto& c : study.cases) cases[c.key] = case_json(c);
    js[w] = std::move(cases);
  }
  write_file(out / "report.md", report.str());
  if (json)
    std::cout << hil::json::dump(js) << std::endl;
  else
    std::cout << (out / "report.md").string() << std::endl;
  return 0;
}

int run_turnpike(const std::string& building, const fs::path& out, bool json) {
  const hil::model::PhModel model = hil::model::load_model(building);
  fs::create_directories(out);
  const auto result = hil::mpc::run_turnpike_study(model, {1.0, 2.0, 4.0, 8.0});
  write_file(out / "turnpike.md", hil::mpc::turnpike_markdown(result));
  hil::mpc::write_turnpike_plot(result, out);
  std::cerr << hil::mpc::turnpike_markdown(result);
  if (json) {
    hil::Json horizons = hil::Json::array();
    for (const auto& r : result) {
      hil::Json h;
      h["T_s"] = num(r.horizon_s);
      h["integral_x2"] = num(r.integral_x2);
      h["integral_W"] = num(r.integral_w);
      h["withdrawn_J"] = num(r.withdrawn_J);
      h["solve_s"] = num(r.solve_s);
      horizons.push_back(std::move(h));
    }
    hil::Json js;
    js["horizons"] = std::move(horizons);
    std::cout << hil::json::dump(js) << std::endl;
  } else {
    std::cout << (out / "turnpike.md").string() << std::endl;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hil-ocp: the paper's energy-optimal and quadratic OCPs on the building model"};
  app.require_subcommand(1);
  std::string building = "deploy/buildings/paper-6storey.toml";
  std::string out = "out/ocp";
  bool json = false, all = false;
  std::string weight = "hamiltonian";

  auto* paper = app.add_subcommand("paper", "the paper's tables and figures (T = 1 s, 301 grid points)");
  paper->add_option("--weight", weight, "state weight: hamiltonian (W = Q) or top-storey")
      ->check(CLI::IsMember({"hamiltonian", "top-storey"}));
  paper->add_flag("--all", all, "both weights");
  paper->add_option("--building", building, "building file")->capture_default_str();
  paper->add_option("--out", out, "output directory")->capture_default_str();
  paper->add_flag("--json", json, "print one JSON object as the last line");
  hil::mpc::PaperStudyOptions options;
  paper->add_option("--top-variant", options.top_storey_variant,
                    "reading of the top-storey weight: dof-energy, state-block, translations, displacement, elements")
      ->check(CLI::IsMember(hil::mpc::top_storey_variants()))
      ->capture_default_str();
  paper->add_option("--top-scale", options.top_storey_scale, "factor on the top-storey weight")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();

  auto* turnpike = app.add_subcommand("turnpike", "the pH problem for T = 1, 2, 4, 8 s: integral of |x|^2");
  turnpike->add_option("--building", building, "building file")->capture_default_str();
  turnpike->add_option("--out", out, "output directory")->capture_default_str();
  turnpike->add_flag("--json", json, "print one JSON object as the last line");

  if (auto rc = hil::parse_cli(app, argc, argv)) return *rc;
  try {
    if (*paper) {
      std::vector<std::string> weights = all ? std::vector<std::string>{"hamiltonian", "top-storey"}
                                             : std::vector<std::string>{weight};
      return run_paper(building, weights, out, json, options);
    }
    if (*turnpike) return run_turnpike(building, out, json);
  } catch (const std::exception& e) {
    std::cerr << "hil-ocp: " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
