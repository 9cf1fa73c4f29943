#pragma once
// Continuous excitation with spatial structure (docs/plant_sim.md, "Continuous excitation"): a turbulent wind
// field over the height of the building and ground motion. Both are ExternalLoads (plant_sim/loads.hpp):
// fixed patterns times scalar signals, so their work enters the energy account as every load's does
// (PlantTruth::external_J).
//
// Wind field (WindFieldLoad). The windward facade's nodes are grouped by height z above the ground (one group
// per storey level); group j has the mean wind of a power law U_j = U_ref (z_j / z_ref)^alpha, the along-wind
// fluctuation u_j'(t) with the Kaimal spectrum of plant_sim/loads.hpp evaluated with U_j (sigma_u = I_ref U_ref
// is the same at every height, as in EN 1991-1-4, 4.4), and between two heights the Davenport coherence
//
//   coh_jk(f) = exp(-C_z f |z_j - z_k| / ((U_j + U_k) / 2)),
//
// so the one-sided cross-spectral matrix is G_jk(f) = sqrt(S_j(f) S_k(f)) coh_jk(f). The n correlated signals
// come from the spectral representation with the double-indexed frequencies of Deodatis (1996, "Simulation of
// ergodic multivariate stochastic processes", J. Eng. Mech. 122(8)): with G(f) = H(f) H(f)^T (Cholesky, H lower
// triangular and real because G is real),
//
//   u_j'(t) = sum_{m=1..j} sum_{l=1..N} H_jm(f_ml) sqrt(2 df) cos(2 pi f_ml t + phi_ml),
//   f_ml = (l - 1) df + m df / n,   df = f_max / N,   phi_ml uniform in [0, 2 pi) from the seed,
//
// whose sample over one period n / df has exactly the target cross-spectrum (averaged over the n frequencies
// of a band df). The force on each node of group j is the linearised drag rho C_d A U_j u_j'(t) along the wind
// direction; the mean drag is not applied (a static load, as for --gust).
//
// Ground motion (GroundMotionLoad). In coordinates relative to the moving ground the equation of motion
// M q'' + D q' + K q = F_u u - M r a_g(t) has the external force f = -M r a_g(t), r the influence vector of the
// direction (1 on every free translational DOF along it, the rigid-body translation; 0 elsewhere). Pattern
// -M r, one signal a_g(t) from a GroundAcceleration:
//   - KanaiTajimiGround: filtered white noise. The stationary process has the one-sided spectrum (Hz)
//       G(f) = G0 (1 + 4 zg^2 (f/fg)^2) / ((1 - (f/fg)^2)^2 + 4 zg^2 (f/fg)^2)              (Kanai-Tajimi)
//     optionally times the Clough-Penzien high-pass (f/ff)^4 / ((1 - (f/ff)^2)^2 + 4 zf^2 (f/ff)^2), which
//     removes the white noise's unbounded ground displacement. It is the spectrum of white noise through the
//     Kanai-Tajimi (and Clough-Penzien) filter, synthesised by the spectral representation
//     a_g(t) = e(t) sum_k sqrt(2 G(f_k) df) cos(2 pi f_k t + phi_k), f_k = k df, with G0 set so that
//     sum_k G(f_k) df = rms^2, and e(t) a trapezoidal envelope (linear rise to 1 over [0, t1], 1 up to t2,
//     linear fall to 0 at t3; none: e = 1).
//   - AccelerogramCsv: a recorded accelerogram, CSV `time_s,a_g` (a_g in m/s^2), linear between rows, zero
//     before the first and after the last row; errors name the file, the line and the reason.
#include <complex>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "model/ph_model.hpp"
#include "plant_sim/loads.hpp"

namespace hil::plant {

struct WindFieldOptions {
  std::vector<int> nodes;                 // 1-based; empty: the windward facade (below)
  int direction = 0;                      // 0 = x, 1 = y (along-wind, global)
  double reference_wind_speed_mps = 20.0; // U_ref at z_ref
  double reference_height_m = 10.0;       // z_ref
  double profile_exponent = 0.16;         // alpha of the power law
  double turbulence_intensity = 0.15;     // I_ref = sigma_u / U_ref
  double integral_length_m = 100.0;       // L of the Kaimal spectrum
  double coherence_decay = 10.0;          // C_z of the Davenport coherence
  double area_m2 = 5.0;                   // tributary area per node
  double drag_coefficient = 1.3;
  double air_density_kg_m3 = 1.25;
  double max_frequency_hz = 10.0;         // f_max
  int n_components = 200;                 // N (per height)
  uint64_t seed = 1;
};

// The windward facade for a wind along `direction`: the nodes above the ground (z above the lowest node's)
// whose coordinate along the direction is the smallest of the building's, with a free DOF along it (1-based).
std::vector<int> windward_facade_nodes(const model::PhModel& model, int direction);

class WindFieldLoad final : public ExternalLoad {
 public:
  // Throws std::invalid_argument for an unknown node or one without a free DOF along the direction, a node at
  // or below the ground, a non-positive parameter.
  WindFieldLoad(const model::PhModel& model, const WindFieldOptions& options);
  const Eigen::MatrixXd& pattern() const override { return pattern_; }  // n_dof x n_heights
  void signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const override;  // drag force per node, N
  std::string describe() const override;
  // u_j'(t) for every height (m/s), in the order of heights_m().
  Eigen::VectorXd velocity_fluctuations_mps(double t_s) const;
  const std::vector<double>& heights_m() const { return heights_m_; }
  const std::vector<double>& mean_wind_mps() const { return mean_wind_mps_; }
  // Target one-sided spectra: S_j(f) and G_jk(f) = sqrt(S_j S_k) coh_jk(f) in (m/s)^2 / Hz; coh_jk(f).
  double spectrum(int j, double f_hz) const;
  double coherence(int j, int k, double f_hz) const;
  double period_s() const { return heights_m_.size() / df_hz_; }
  const WindFieldOptions& options() const { return options_; }

 private:
  WindFieldOptions options_;
  Eigen::MatrixXd pattern_;
  std::vector<double> heights_m_, mean_wind_mps_, force_per_velocity_Ns_m_;
  double df_hz_ = 0.0;
  int n_ = 0, N_ = 0;
  // b_[(j * n + m) * N + l] = H_jm(f_ml) sqrt(2 df) exp(i phi_ml) for m <= j (0 otherwise).
  std::vector<std::complex<double>> b_;
};

// a_g(t) in m/s^2: deterministic, cheap, a pure function of t (the integrator calls it at any t).
class GroundAcceleration {
 public:
  virtual ~GroundAcceleration() = default;
  virtual double at(double t_s) const = 0;
  virtual std::string describe() const = 0;
};

struct KanaiTajimiOptions {
  double ground_frequency_hz = 2.5;      // fg (Kanai-Tajimi; 15.6 rad/s, Tajimi's firm ground)
  double ground_damping = 0.6;           // zg
  double filter_frequency_hz = 0.25;     // ff (Clough-Penzien); <= 0: Kanai-Tajimi alone
  double filter_damping = 0.6;           // zf
  double rms_mps2 = 1.0;                 // RMS of the stationary process over (0, f_max]
  double max_frequency_hz = 25.0;
  int n_components = 1000;
  // Trapezoidal envelope (s): rise over [0, t1], hold to t2, fall to 0 at t3; all 0: none (stationary).
  double envelope_rise_end_s = 0.0, envelope_hold_end_s = 0.0, envelope_end_s = 0.0;
  uint64_t seed = 1;
};

class KanaiTajimiGround final : public GroundAcceleration {
 public:
  explicit KanaiTajimiGround(const KanaiTajimiOptions& options);  // std::invalid_argument for bad parameters
  double at(double t_s) const override;
  std::string describe() const override;
  double stationary_at(double t_s) const;   // without the envelope
  double envelope(double t_s) const;
  double spectrum(double f_hz) const;       // G(f), (m/s^2)^2 / Hz, normalised
  double period_s() const { return 1.0 / df_hz_; }

 private:
  KanaiTajimiOptions o_;
  double df_hz_ = 0.0, g0_ = 1.0;
  std::vector<std::complex<double>> b_;     // sqrt(2 G(f_k) df) exp(i phi_k), k = 1..N
  double shape(double f_hz) const;          // G / G0
};

class AccelerogramCsv final : public GroundAcceleration {
 public:
  // std::runtime_error naming the file, the line and the reason.
  explicit AccelerogramCsv(const std::string& path);
  double at(double t_s) const override;
  std::string describe() const override;
  int n_samples() const { return static_cast<int>(time_s_.size()); }

 private:
  std::string path_;
  std::vector<double> time_s_, a_mps2_;
};

class GroundMotionLoad final : public ExternalLoad {
 public:
  // direction 0 = x, 1 = y, 2 = z. Throws std::invalid_argument if the model has no DOF labels or no free DOF
  // along the direction.
  GroundMotionLoad(const model::PhModel& model, int direction, std::shared_ptr<const GroundAcceleration> ground);
  const Eigen::MatrixXd& pattern() const override { return pattern_; }  // -M r
  void signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const override { s[0] = ground_->at(t_s); }
  std::string describe() const override;

 private:
  Eigen::MatrixXd pattern_;
  int direction_ = 0;
  std::shared_ptr<const GroundAcceleration> ground_;
};

}  // namespace hil::plant
