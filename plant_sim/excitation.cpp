#include "plant_sim/excitation.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "plant_sim/random.hpp"

namespace hil::plant {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// Own random streams for the wind field and the ground motion, so that neither repeats the phases of --gust
// or the sensor noise, which take the seed as it is.
constexpr uint64_t kWindStream = 0x57494e444649454cULL;    // "WINDFIEL"
constexpr uint64_t kGroundStream = 0x47524f554e444d4fULL;  // "GROUNDMO"

// exp(i 2 pi df t)^k for k = 0..n-1 by recurrence from one sincos (relative error about k * 1e-16).
void phasors(double df_hz, double t_s, int n, std::vector<std::complex<double>>& out) {
  out.resize(static_cast<size_t>(n));
  const std::complex<double> w = std::polar(1.0, kTwoPi * df_hz * t_s);
  std::complex<double> z(1.0, 0.0);
  for (int k = 0; k < n; ++k) {
    out[static_cast<size_t>(k)] = z;
    z *= w;
  }
}

const char* axis_name(int d) { return d == 0 ? "x" : d == 1 ? "y" : "z"; }

}  // namespace

std::vector<int> windward_facade_nodes(const model::PhModel& model, int direction) {
  if (model.nodes.empty()) return {};
  double zmin = model.nodes[0].z(), cmin = model.nodes[0][direction];
  for (const auto& p : model.nodes) {
    zmin = std::min(zmin, p.z());
    cmin = std::min(cmin, p[direction]);
  }
  std::vector<int> out;
  for (size_t i = 0; i < model.nodes.size(); ++i) {
    const auto& p = model.nodes[i];
    if (p.z() > zmin + 1e-6 && std::abs(p[direction] - cmin) < 1e-6 &&
        detail::find_dof(model, static_cast<int>(i), direction) >= 0)
      out.push_back(static_cast<int>(i) + 1);
  }
  return out;
}

WindFieldLoad::WindFieldLoad(const model::PhModel& model, const WindFieldOptions& options) : options_(options) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("wind field: " + what); };
  const auto& o = options_;
  if (o.direction < 0 || o.direction > 1) bad("the direction must be x or y (horizontal)");
  if (!(o.reference_wind_speed_mps > 0) || !(o.reference_height_m > 0) || !(o.profile_exponent >= 0) ||
      !(o.turbulence_intensity > 0) || !(o.integral_length_m > 0) || !(o.coherence_decay >= 0) ||
      !(o.area_m2 > 0) || !(o.drag_coefficient > 0) || !(o.air_density_kg_m3 > 0) || !(o.max_frequency_hz > 0) ||
      o.n_components < 1)
    bad("every parameter must be positive (the profile exponent and the coherence decay >= 0)");
  if (model.dofs.size() != static_cast<size_t>(model.n_dof()) || model.nodes.empty())
    bad("the model has no node coordinates or DOF labels");
  if (options_.nodes.empty()) options_.nodes = windward_facade_nodes(model, o.direction);
  if (options_.nodes.empty()) bad("no windward facade nodes found");
  double zmin = model.nodes[0].z();
  for (const auto& p : model.nodes) zmin = std::min(zmin, p.z());
  // Group the nodes by height (1 mm).
  std::map<long, std::vector<int>> by_height;  // height in mm -> DOFs
  for (int node : options_.nodes) {
    if (node < 1 || node > static_cast<int>(model.nodes.size()))
      bad("node " + std::to_string(node) + " does not exist (1.." + std::to_string(model.nodes.size()) + ")");
    const int dof = detail::find_dof(model, node - 1, o.direction);
    if (dof < 0) bad("node " + std::to_string(node) + " has no free DOF along the wind direction");
    const double z = model.nodes[static_cast<size_t>(node - 1)].z() - zmin;
    if (!(z > 1e-6)) bad("node " + std::to_string(node) + " is at the ground (z = 0)");
    by_height[std::lround(z * 1e3)].push_back(dof);
  }
  n_ = static_cast<int>(by_height.size());
  N_ = o.n_components;
  df_hz_ = o.max_frequency_hz / N_;
  pattern_ = Eigen::MatrixXd::Zero(model.n_dof(), n_);
  int j = 0;
  for (const auto& [z_mm, dofs] : by_height) {
    const double z = z_mm * 1e-3;
    heights_m_.push_back(z);
    const double u = o.reference_wind_speed_mps * std::pow(z / o.reference_height_m, o.profile_exponent);
    mean_wind_mps_.push_back(u);
    force_per_velocity_Ns_m_.push_back(o.air_density_kg_m3 * o.drag_coefficient * o.area_m2 * u);
    for (int dof : dofs) pattern_(dof, j) = 1.0;
    ++j;
  }
  // H(f_ml) for every m and l (Cholesky of G; G is positive definite: a product of exp(-a |dz|) kernels with
  // positive weights; should rounding break that near f = 0, its symmetric square root is used instead).
  b_.assign(static_cast<size_t>(n_) * n_ * N_, {0.0, 0.0});
  Random rng(o.seed ^ kWindStream);
  Eigen::MatrixXd G(n_, n_);
  for (int m = 0; m < n_; ++m) {
    for (int l = 0; l < N_; ++l) {
      const double f = l * df_hz_ + (m + 1) * df_hz_ / n_;
      for (int a = 0; a < n_; ++a)
        for (int c = 0; c < n_; ++c) G(a, c) = std::sqrt(spectrum(a, f) * spectrum(c, f)) * coherence(a, c, f);
      Eigen::MatrixXd H;
      Eigen::LLT<Eigen::MatrixXd> llt(G);
      if (llt.info() == Eigen::Success) {
        H = llt.matrixL();
      } else {
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G);
        H = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
      }
      const std::complex<double> phase = std::polar(1.0, kTwoPi * rng.uniform());
      for (int a = 0; a < n_; ++a)
        b_[(static_cast<size_t>(a) * n_ + m) * N_ + l] = H(a, m) * std::sqrt(2.0 * df_hz_) * phase;
    }
  }
}

double WindFieldLoad::spectrum(int j, double f_hz) const {
  GustOptions g;
  g.mean_wind_speed_mps = mean_wind_mps_[static_cast<size_t>(j)];
  g.turbulence_intensity = options_.turbulence_intensity * options_.reference_wind_speed_mps / g.mean_wind_speed_mps;
  g.integral_length_m = options_.integral_length_m;
  return kaimal_spectrum(f_hz, g);
}

double WindFieldLoad::coherence(int j, int k, double f_hz) const {
  const double dz = std::abs(heights_m_[static_cast<size_t>(j)] - heights_m_[static_cast<size_t>(k)]);
  const double u = 0.5 * (mean_wind_mps_[static_cast<size_t>(j)] + mean_wind_mps_[static_cast<size_t>(k)]);
  return std::exp(-options_.coherence_decay * f_hz * dz / u);
}

Eigen::VectorXd WindFieldLoad::velocity_fluctuations_mps(double t_s) const {
  // u_j = Re sum_m exp(i 2 pi m df/n t) sum_l b_jml exp(i 2 pi (l-1) df t)
  thread_local std::vector<std::complex<double>> w;
  phasors(df_hz_, t_s, N_, w);
  Eigen::VectorXd u = Eigen::VectorXd::Zero(n_);
  for (int m = 0; m < n_; ++m) {
    const std::complex<double> v = std::polar(1.0, kTwoPi * (m + 1) * df_hz_ / n_ * t_s);
    for (int j = m; j < n_; ++j) {
      const std::complex<double>* b = &b_[(static_cast<size_t>(j) * n_ + m) * N_];
      std::complex<double> acc(0.0, 0.0);
      for (int l = 0; l < N_; ++l) acc += b[l] * w[static_cast<size_t>(l)];
      u[j] += (v * acc).real();
    }
  }
  return u;
}

void WindFieldLoad::signals(double t_s, Eigen::Ref<Eigen::VectorXd> s) const {
  const Eigen::VectorXd u = velocity_fluctuations_mps(t_s);
  for (int j = 0; j < n_; ++j) s[j] = force_per_velocity_Ns_m_[static_cast<size_t>(j)] * u[j];
}

std::string WindFieldLoad::describe() const {
  std::ostringstream os;
  os << "Kaimal wind field with Davenport coherence (C_z = " << options_.coherence_decay << ") on "
     << options_.nodes.size() << " facade nodes at " << n_ << " heights along " << axis_name(options_.direction)
     << ": U = " << options_.reference_wind_speed_mps << " m/s at " << options_.reference_height_m
     << " m (power law, alpha " << options_.profile_exponent << "; " << mean_wind_mps_.front() << ".."
     << mean_wind_mps_.back() << " m/s), I = " << options_.turbulence_intensity << ", L = "
     << options_.integral_length_m << " m, " << N_ << " components per height up to " << options_.max_frequency_hz
     << " Hz (period " << period_s() << " s), seed " << options_.seed;
  return os.str();
}

KanaiTajimiGround::KanaiTajimiGround(const KanaiTajimiOptions& options) : o_(options) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("ground motion: " + what); };
  if (!(o_.ground_frequency_hz > 0) || !(o_.ground_damping > 0) || !(o_.filter_damping > 0) ||
      !(o_.rms_mps2 >= 0) || !(o_.max_frequency_hz > 0) || o_.n_components < 1)
    bad("the frequencies, dampings, f_max and the number of components must be positive, the RMS >= 0");
  const double t1 = o_.envelope_rise_end_s, t2 = o_.envelope_hold_end_s, t3 = o_.envelope_end_s;
  if (t1 != 0 || t2 != 0 || t3 != 0) {
    if (!(t1 >= 0 && t2 >= t1 && t3 > t2)) bad("the envelope needs 0 <= t1 <= t2 < t3");
  }
  df_hz_ = o_.max_frequency_hz / o_.n_components;
  double sum = 0.0;
  for (int k = 1; k <= o_.n_components; ++k) sum += shape(k * df_hz_) * df_hz_;
  g0_ = o_.rms_mps2 * o_.rms_mps2 / sum;
  Random rng(o_.seed ^ kGroundStream);
  b_.resize(static_cast<size_t>(o_.n_components));
  for (int k = 1; k <= o_.n_components; ++k)
    b_[static_cast<size_t>(k - 1)] = std::sqrt(2.0 * spectrum(k * df_hz_) * df_hz_) * std::polar(1.0, kTwoPi * rng.uniform());
}

double KanaiTajimiGround::shape(double f) const {
  const double r = f / o_.ground_frequency_hz, zg = o_.ground_damping;
  double g = (1.0 + 4.0 * zg * zg * r * r) / ((1.0 - r * r) * (1.0 - r * r) + 4.0 * zg * zg * r * r);
  if (o_.filter_frequency_hz > 0) {
    const double s = f / o_.filter_frequency_hz, zf = o_.filter_damping;
    g *= s * s * s * s / ((1.0 - s * s) * (1.0 - s * s) + 4.0 * zf * zf * s * s);
  }
  return g;
}

double KanaiTajimiGround::spectrum(double f_hz) const { return g0_ * shape(f_hz); }

double KanaiTajimiGround::envelope(double t) const {
  const double t1 = o_.envelope_rise_end_s, t2 = o_.envelope_hold_end_s, t3 = o_.envelope_end_s;
  if (t1 == 0 && t2 == 0 && t3 == 0) return 1.0;
  if (t <= 0 || t >= t3) return 0.0;
  if (t < t1) return t / t1;
  if (t <= t2) return 1.0;
  return (t3 - t) / (t3 - t2);
}

double KanaiTajimiGround::stationary_at(double t_s) const {
  // sum_k Re(b_k exp(i 2 pi k df t)), k = 1..N
  thread_local std::vector<std::complex<double>> w;
  phasors(df_hz_, t_s, o_.n_components + 1, w);
  std::complex<double> acc(0.0, 0.0);
  for (int k = 0; k < o_.n_components; ++k) acc += b_[static_cast<size_t>(k)] * w[static_cast<size_t>(k + 1)];
  return acc.real();
}

double KanaiTajimiGround::at(double t_s) const {
  const double e = envelope(t_s);
  return e == 0.0 ? 0.0 : e * stationary_at(t_s);
}

std::string KanaiTajimiGround::describe() const {
  std::ostringstream os;
  os << (o_.filter_frequency_hz > 0 ? "Clough-Penzien" : "Kanai-Tajimi") << " ground acceleration: fg = "
     << o_.ground_frequency_hz << " Hz, zg = " << o_.ground_damping;
  if (o_.filter_frequency_hz > 0) os << ", ff = " << o_.filter_frequency_hz << " Hz, zf = " << o_.filter_damping;
  os << ", RMS " << o_.rms_mps2 << " m/s^2, " << o_.n_components << " components up to " << o_.max_frequency_hz
     << " Hz (period " << period_s() << " s), envelope ";
  if (o_.envelope_end_s > 0)
    os << o_.envelope_rise_end_s << "/" << o_.envelope_hold_end_s << "/" << o_.envelope_end_s << " s";
  else
    os << "none";
  os << ", seed " << o_.seed;
  return os.str();
}

AccelerogramCsv::AccelerogramCsv(const std::string& path) : path_(path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("accelerogram CSV '" + path + "': cannot open the file; check --ground-csv");
  auto fail = [&](int line, const std::string& what) {
    throw std::runtime_error("accelerogram CSV '" + path + "', line " + std::to_string(line) + ": " + what +
                             " (format: docs/plant_sim.md, \"Continuous excitation\")");
  };
  std::string line;
  int line_no = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = detail::trim(line);
    if (t.empty() || t[0] == '#') continue;
    const auto cells = detail::split_csv_line(t);
    if (!header) {
      if (cells.size() != 2 || cells[0] != "time_s" || cells[1] != "a_g")
        fail(line_no, "the header must be 'time_s,a_g' (a_g in m/s^2), got '" + t + "'");
      header = true;
      continue;
    }
    if (cells.size() != 2) fail(line_no, "row has " + std::to_string(cells.size()) + " cells, expected 2");
    bool ok_t = false, ok_a = false;
    const double time = detail::parse_number(cells[0], ok_t);
    const double a = detail::parse_number(cells[1], ok_a);
    if (!ok_t) fail(line_no, "time_s '" + cells[0] + "' is not a finite number");
    if (!ok_a) fail(line_no, "a_g '" + cells[1] + "' is not a finite number");
    if (!time_s_.empty() && !(time > time_s_.back())) fail(line_no, "time_s must increase strictly");
    time_s_.push_back(time);
    a_mps2_.push_back(a);
  }
  if (!header) throw std::runtime_error("accelerogram CSV '" + path + "': no header line 'time_s,a_g'");
  if (time_s_.empty()) throw std::runtime_error("accelerogram CSV '" + path + "': no data rows");
}

double AccelerogramCsv::at(double t_s) const {
  if (t_s < time_s_.front() || t_s > time_s_.back()) return 0.0;
  if (time_s_.size() == 1) return a_mps2_.front();
  auto it = std::upper_bound(time_s_.begin(), time_s_.end(), t_s);
  if (it == time_s_.end()) return a_mps2_.back();
  const size_t k = static_cast<size_t>(it - time_s_.begin());  // time_s_[k-1] <= t < time_s_[k]
  const double w = (t_s - time_s_[k - 1]) / (time_s_[k] - time_s_[k - 1]);
  return (1.0 - w) * a_mps2_[k - 1] + w * a_mps2_[k];
}

std::string AccelerogramCsv::describe() const {
  std::ostringstream os;
  double peak = 0.0;
  for (double a : a_mps2_) peak = std::max(peak, std::abs(a));
  os << "accelerogram " << path_ << ": " << time_s_.size() << " samples over [" << time_s_.front() << ", "
     << time_s_.back() << "] s, peak " << peak << " m/s^2";
  return os.str();
}

GroundMotionLoad::GroundMotionLoad(const model::PhModel& model, int direction,
                                   std::shared_ptr<const GroundAcceleration> ground)
    : direction_(direction), ground_(std::move(ground)) {
  if (!ground_) throw std::invalid_argument("ground motion: no acceleration signal");
  if (direction < 0 || direction > 2) throw std::invalid_argument("ground motion: the direction must be x, y or z");
  if (model.dofs.size() != static_cast<size_t>(model.n_dof()))
    throw std::invalid_argument("ground motion: the model has no DOF labels, so the influence vector is unknown");
  Eigen::VectorXd r = Eigen::VectorXd::Zero(model.n_dof());
  for (int i = 0; i < model.n_dof(); ++i)
    if (model.dofs[static_cast<size_t>(i)].component == direction) r[i] = 1.0;
  if (r.sum() == 0.0)
    throw std::invalid_argument(std::string("ground motion: no free DOF along ") + axis_name(direction));
  pattern_ = -(model.M * r);
}

std::string GroundMotionLoad::describe() const {
  return std::string("ground motion along ") + axis_name(direction_) + " (f = -M r a_g): " + ground_->describe();
}

}  // namespace hil::plant
