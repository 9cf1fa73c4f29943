#include "plant_sim/loads.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "plant_sim/random.hpp"

namespace hil::plant {
namespace {
constexpr const char* kComponentNames[6] = {"ux", "uy", "uz", "rx", "ry", "rz"};
}  // namespace

namespace detail {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(trim(cell));
  return out;
}

double parse_number(const std::string& cell, bool& ok) {
  ok = false;
  try {
    size_t used = 0;
    const double v = std::stod(cell, &used);
    ok = used == cell.size() && std::isfinite(v);
    return v;
  } catch (...) {
    return 0.0;
  }
}

int find_dof(const model::PhModel& model, int node, int component) {
  for (size_t i = 0; i < model.dofs.size(); ++i)
    if (model.dofs[i].node == node && model.dofs[i].component == component) return static_cast<int>(i);
  return -1;
}

}  // namespace detail

using detail::find_dof;
using detail::trim;

WindCsvLoad::WindCsvLoad(const model::PhModel& model, const std::string& path) : path_(path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("wind CSV '" + path + "': cannot open the file; check --wind-csv");
  auto fail = [&](int line, const std::string& what) {
    throw std::runtime_error("wind CSV '" + path + "', line " + std::to_string(line) + ": " + what +
                             " (format: docs/plant_sim.md, \"Wind CSV\")");
  };
  if (model.dofs.size() != static_cast<size_t>(model.n_dof()))
    throw std::runtime_error("wind CSV '" + path + "': the model has no DOF labels, so nodal loads cannot be placed");
  std::string line;
  int line_no = 0;
  std::vector<int> dof_of_column;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    const auto cells = detail::split_csv_line(t);
    if (dof_of_column.empty()) {
      if (cells.size() < 2 || cells[0] != "time_s")
        fail(line_no, "the header must be time_s followed by at least one <node>:<component> column");
      for (size_t c = 1; c < cells.size(); ++c) {
        const auto colon = cells[c].find(':');
        if (colon == std::string::npos) fail(line_no, "column '" + cells[c] + "' is not <node>:<component>");
        int node = 0;
        try {
          node = std::stoi(cells[c].substr(0, colon));
        } catch (...) {
          fail(line_no, "column '" + cells[c] + "': the node is not a number");
        }
        const std::string comp = cells[c].substr(colon + 1);
        int component = -1;
        for (int k = 0; k < 6; ++k)
          if (comp == kComponentNames[k]) component = k;
        if (component < 0) fail(line_no, "column '" + cells[c] + "': component must be one of ux uy uz rx ry rz");
        if (node < 1 || node > static_cast<int>(model.nodes.size()))
          fail(line_no, "column '" + cells[c] + "': node " + std::to_string(node) + " does not exist (1.." +
                            std::to_string(model.nodes.size()) + ")");
        const int dof = find_dof(model, node - 1, component);
        if (dof < 0) fail(line_no, "column '" + cells[c] + "': that DOF is fixed by a support or absent");
        dof_of_column.push_back(dof);
      }
      pattern_ = Eigen::MatrixXd::Zero(model.n_dof(), static_cast<int>(dof_of_column.size()));
      for (size_t c = 0; c < dof_of_column.size(); ++c) pattern_(dof_of_column[c], static_cast<int>(c)) = 1.0;
      continue;
    }
    if (cells.size() != dof_of_column.size() + 1)
      fail(line_no, "row has " + std::to_string(cells.size()) + " cells, the header " +
                        std::to_string(dof_of_column.size() + 1));
    Eigen::VectorXd row(static_cast<int>(dof_of_column.size()));
    double time = 0.0;
    for (size_t c = 0; c < cells.size(); ++c) {
      double v = 0.0;
      try {
        size_t used = 0;
        v = std::stod(cells[c], &used);
        if (used != cells[c].size()) throw std::invalid_argument("trailing");
      } catch (...) {
        fail(line_no, "cell '" + cells[c] + "' is not a number");
      }
      if (!std::isfinite(v)) fail(line_no, "cell '" + cells[c] + "' is not finite");
      if (c == 0) time = v; else row[static_cast<int>(c) - 1] = v;
    }
    if (!time_s_.empty() && !(time > time_s_.back())) fail(line_no, "time_s must increase strictly");
    time_s_.push_back(time);
    rows_.push_back(row);
  }
  if (dof_of_column.empty()) throw std::runtime_error("wind CSV '" + path + "': no header line");
  if (time_s_.empty()) throw std::runtime_error("wind CSV '" + path + "': no data rows");
}

void WindCsvLoad::signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const {
  if (t_s <= time_s_.front()) { s = rows_.front(); return; }
  if (t_s >= time_s_.back()) { s = rows_.back(); return; }
  const auto it = std::upper_bound(time_s_.begin(), time_s_.end(), t_s);
  const size_t k = static_cast<size_t>(it - time_s_.begin());  // time_s_[k-1] <= t < time_s_[k]
  const double w = (t_s - time_s_[k - 1]) / (time_s_[k] - time_s_[k - 1]);
  s = (1.0 - w) * rows_[k - 1] + w * rows_[k];
}

std::string WindCsvLoad::describe() const {
  std::ostringstream os;
  os << "wind CSV " << path_ << ": " << pattern_.cols() << " DOFs, " << time_s_.size() << " samples over ["
     << time_s_.front() << ", " << time_s_.back() << "] s";
  return os.str();
}

double kaimal_spectrum(double f_hz, const GustOptions& o) {
  const double sigma = o.turbulence_intensity * o.mean_wind_speed_mps;
  const double fl = f_hz * o.integral_length_m / o.mean_wind_speed_mps;
  return sigma * sigma / f_hz * 6.8 * fl / std::pow(1.0 + 10.2 * fl, 5.0 / 3.0);
}

GustLoad::GustLoad(const model::PhModel& model, const GustOptions& options) : options_(options) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("gust: " + what); };
  if (options_.nodes.empty()) bad("no nodes given (--gust-nodes)");
  if (options_.direction < 0 || options_.direction > 2) bad("direction must be x, y or z");
  if (!(options_.mean_wind_speed_mps > 0) || !(options_.turbulence_intensity > 0) ||
      !(options_.integral_length_m > 0) || !(options_.area_m2 > 0) || !(options_.drag_coefficient > 0) ||
      !(options_.air_density_kg_m3 > 0) || !(options_.max_frequency_hz > 0) || options_.n_components < 1)
    bad("every parameter must be positive");
  pattern_ = Eigen::MatrixXd::Zero(model.n_dof(), 1);
  for (int node : options_.nodes) {
    if (node < 1 || node > static_cast<int>(model.nodes.size()))
      bad("node " + std::to_string(node) + " does not exist (1.." + std::to_string(model.nodes.size()) + ")");
    const int dof = find_dof(model, node - 1, options_.direction);
    if (dof < 0) bad("node " + std::to_string(node) + " has no free DOF along the gust direction");
    pattern_(dof, 0) = 1.0;
  }
  const int n = options_.n_components;
  const double df = options_.max_frequency_hz / n;
  omega_rad_s_.resize(n);
  amplitude_mps_.resize(n);
  phase_rad_.resize(n);
  Random rng(options_.seed);
  for (int k = 0; k < n; ++k) {
    const double f = (k + 1) * df;
    omega_rad_s_[k] = 2.0 * std::numbers::pi * f;
    amplitude_mps_[k] = std::sqrt(2.0 * kaimal_spectrum(f, options_) * df);
    phase_rad_[k] = 2.0 * std::numbers::pi * rng.uniform();
  }
  force_per_velocity_Ns_m_ =
      options_.air_density_kg_m3 * options_.drag_coefficient * options_.area_m2 * options_.mean_wind_speed_mps;
}

double GustLoad::velocity_fluctuation_mps(double t_s) const {
  double u = 0.0;
  for (int k = 0; k < omega_rad_s_.size(); ++k) u += amplitude_mps_[k] * std::cos(omega_rad_s_[k] * t_s + phase_rad_[k]);
  return u;
}

void GustLoad::signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const {
  s[0] = force_per_velocity_Ns_m_ * velocity_fluctuation_mps(t_s);
}

std::string GustLoad::describe() const {
  std::ostringstream os;
  os << "Kaimal gust on " << options_.nodes.size() << " nodes along " << "xyz"[options_.direction]
     << ": U = " << options_.mean_wind_speed_mps << " m/s, I = " << options_.turbulence_intensity
     << ", L = " << options_.integral_length_m << " m, " << options_.n_components << " components up to "
     << options_.max_frequency_hz << " Hz, seed " << options_.seed;
  return os.str();
}

}  // namespace hil::plant
