#pragma once
// External loads on the structure beyond the paper (which has none): a wind load time series read from a
// CSV file and a seeded gust generator with a documented spectrum.
//
// Every load is written as a sum of fixed spatial patterns times scalar signals,
//
//   f_ext(t) = P s(t),   P: n_dof x n_signals (nodal forces in N per unit signal),  s(t): n_signals,
//
// so that the integrator (plant_sim/integrator.hpp) can project P once onto its coordinates and only
// evaluates the n_signals scalars inside the right-hand side. The power the load supplies is
// f_ext^T q' = s^T P^T q', integrated by the integrator as a quadrature (PlantTruth::external_J).
//
// Wind CSV format (docs/plant_sim.md, "Wind CSV"): a header line `time_s,<node>:<component>,...` where <node>
// is the 1-based node number of the building (model.nodes[node-1]; the numbering of the paper tower,
// docs/paper-6storey.md) and <component> one of ux, uy, uz (force, N) or rx, ry, rz (moment, N m); then
// one row per sample with strictly increasing time_s. Between samples the load is interpolated linearly,
// before the first sample it is the first row, after the last the last row. '#' starts a comment line.
//
// Gusts: the along-wind velocity fluctuation u'(t) has the Kaimal spectrum (Eurocode EN 1991-1-4, Annex B)
//
//   f S_u(f) / sigma_u^2 = 6.8 f_L / (1 + 10.2 f_L)^(5/3),   f_L = f L / U,
//
// (sigma_u = turbulence_intensity * U, L = integral length scale) and is synthesised by the spectral
// representation method (Shinozuka and Deodatis 1991): u'(t) = sum_k sqrt(2 S_u(f_k) df) cos(2 pi f_k t + phi_k)
// over n_components equally spaced frequencies in (0, f_max], phases phi_k uniform from the seed. The nodal
// force is the linearised quasi-steady drag F(t) = rho C_d A U u'(t) along the wind direction, on every
// listed node (fully coherent gust: one u'(t) for all of them). The mean drag 1/2 rho C_d A U^2 is NOT
// applied (it is a static load; add it to the wind CSV if wanted).
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"

namespace hil::plant {

// f_ext(t) = pattern() * signals(t). Implementations must be deterministic and cheap: signals() is called
// in every right-hand-side evaluation of the integrator.
class ExternalLoad {
 public:
  virtual ~ExternalLoad() = default;
  virtual const Eigen::MatrixXd& pattern() const = 0;  // n_dof x n_signals
  virtual void signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const = 0;
  virtual std::string describe() const = 0;
  int n_signals() const { return static_cast<int>(pattern().cols()); }
};

// A nodal load time series from a CSV file (format above).
class WindCsvLoad final : public ExternalLoad {
 public:
  // Throws std::runtime_error naming the file, the line and what is wrong (unknown node or component, a
  // fixed DOF, a row of the wrong length, a non-number, time not increasing).
  WindCsvLoad(const model::PhModel& model, const std::string& path);
  const Eigen::MatrixXd& pattern() const override { return pattern_; }
  void signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const override;
  std::string describe() const override;
  int n_samples() const { return static_cast<int>(time_s_.size()); }

 private:
  std::string path_;
  Eigen::MatrixXd pattern_;             // unit columns at the listed DOFs
  std::vector<double> time_s_;
  std::vector<Eigen::VectorXd> rows_;   // one per sample, n_signals
};

struct GustOptions {
  std::vector<int> nodes;                 // 1-based node numbers the gust acts on
  int direction = 0;                      // 0 = x, 1 = y, 2 = z (global)
  double mean_wind_speed_mps = 20.0;      // U
  double turbulence_intensity = 0.15;     // sigma_u / U
  double integral_length_m = 100.0;       // L of the Kaimal spectrum
  double area_m2 = 5.0;                   // tributary area per node
  double drag_coefficient = 1.3;
  double air_density_kg_m3 = 1.25;
  double max_frequency_hz = 10.0;         // f_max
  int n_components = 200;
  uint64_t seed = 1;
};

// Kaimal one-sided spectrum S_u(f) in (m/s)^2/Hz, as documented above.
double kaimal_spectrum(double f_hz, const GustOptions& options);

class GustLoad final : public ExternalLoad {
 public:
  // Throws std::invalid_argument for an unknown or fixed node, a non-positive parameter.
  GustLoad(const model::PhModel& model, const GustOptions& options);
  const Eigen::MatrixXd& pattern() const override { return pattern_; }
  void signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const override;
  std::string describe() const override;
  // The velocity fluctuation u'(t) in m/s (signals() returns the force rho C_d A U u'(t) per node).
  double velocity_fluctuation_mps(double t_s) const;
  const GustOptions& options() const { return options_; }

 private:
  GustOptions options_;
  Eigen::MatrixXd pattern_;             // n_dof x 1: 1 at the listed nodes' DOF along `direction`
  Eigen::VectorXd omega_rad_s_, amplitude_mps_, phase_rad_;
  double force_per_velocity_Ns_m_ = 0.0;
};

// Helpers the CSV loads share (plant_sim/loads.cpp, plant_sim/excitation.cpp).
namespace detail {
std::string trim(const std::string& s);                       // without leading and trailing blanks
std::vector<std::string> split_csv_line(const std::string& line);  // cells, each trimmed
double parse_number(const std::string& cell, bool& ok);      // the whole cell as a finite number
int find_dof(const model::PhModel& model, int node, int component);  // DOF of (0-based node, component), or -1
}  // namespace detail

}  // namespace hil::plant
