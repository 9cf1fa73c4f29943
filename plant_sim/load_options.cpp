#include "plant_sim/load_options.hpp"

#include <stdexcept>

namespace hil::plant {
namespace {

int axis(const std::string& name) { return name == "x" ? 0 : name == "y" ? 1 : 2; }

}  // namespace

void add_load_options(CLI::App& app, LoadOptions& o) {
  app.add_option("--wind-csv", o.wind_csv, "wind load time series (format: docs/plant_sim.md, \"Wind CSV\")");
  auto& g = o.gust_options;
  app.add_flag("--gust", o.gust, "add a Kaimal gust load (see --gust-*)");
  app.add_option("--gust-nodes", g.nodes, "1-based nodes the gust acts on")->delimiter(',');
  app.add_option("--gust-direction", o.gust_direction, "x | y | z")->check(CLI::IsMember({"x", "y", "z"}))->capture_default_str();
  app.add_option("--gust-mean-wind-mps", g.mean_wind_speed_mps, "mean wind speed U")->capture_default_str();
  app.add_option("--gust-intensity", g.turbulence_intensity, "turbulence intensity sigma_u / U")->capture_default_str();
  app.add_option("--gust-length-m", g.integral_length_m, "integral length scale L")->capture_default_str();
  app.add_option("--gust-area-m2", g.area_m2, "tributary area per node")->capture_default_str();
  app.add_option("--gust-drag", g.drag_coefficient, "drag coefficient")->capture_default_str();
  app.add_option("--gust-max-frequency-hz", g.max_frequency_hz, "highest synthesised frequency")->capture_default_str();
  app.add_option("--gust-components", g.n_components, "number of harmonics")->capture_default_str();

  auto& w = o.wind_field_options;
  app.add_flag("--wind-field", o.wind_field,
               "add a turbulent wind field: Kaimal on every storey's facade nodes, Davenport coherence between "
               "heights, power-law mean wind (see --wind-*; docs/plant_sim.md, \"Continuous excitation\")");
  app.add_option("--wind-nodes", w.nodes, "1-based nodes (default: the windward facade)")->delimiter(',');
  app.add_option("--wind-direction", o.wind_field_direction, "x | y")->check(CLI::IsMember({"x", "y"}))->capture_default_str();
  app.add_option("--wind-speed-mps", w.reference_wind_speed_mps, "mean wind U_ref at the reference height")->capture_default_str();
  app.add_option("--wind-reference-height-m", w.reference_height_m, "reference height z_ref")->capture_default_str();
  app.add_option("--wind-profile-exponent", w.profile_exponent, "power law U(z) = U_ref (z / z_ref)^alpha")->capture_default_str();
  app.add_option("--wind-intensity", w.turbulence_intensity, "turbulence intensity at z_ref (sigma_u / U_ref, sigma_u the same at every height)")->capture_default_str();
  app.add_option("--wind-length-m", w.integral_length_m, "integral length scale L of the Kaimal spectrum")->capture_default_str();
  app.add_option("--wind-coherence-decay", w.coherence_decay, "C_z of coh = exp(-C_z f dz / U)")->capture_default_str();
  app.add_option("--wind-area-m2", w.area_m2, "tributary area per node")->capture_default_str();
  app.add_option("--wind-drag", w.drag_coefficient, "drag coefficient")->capture_default_str();
  app.add_option("--wind-max-frequency-hz", w.max_frequency_hz, "highest synthesised frequency")->capture_default_str();
  app.add_option("--wind-components", w.n_components, "harmonics per height")->capture_default_str();

  auto& k = o.ground_options;
  app.add_option("--ground", o.ground,
                 "ground acceleration: none | kanai-tajimi | clough-penzien (filtered white noise) | csv "
                 "(--ground-csv); docs/plant_sim.md, \"Continuous excitation\"")
      ->check(CLI::IsMember({"none", "kanai-tajimi", "clough-penzien", "csv"}))->capture_default_str();
  app.add_option("--ground-direction", o.ground_direction, "x | y | z")->check(CLI::IsMember({"x", "y", "z"}))->capture_default_str();
  app.add_option("--ground-csv", o.ground_csv, "accelerogram, CSV time_s,a_g (m/s^2)");
  app.add_option("--ground-frequency-hz", k.ground_frequency_hz, "Kanai-Tajimi fg")->capture_default_str();
  app.add_option("--ground-damping", k.ground_damping, "Kanai-Tajimi zeta_g")->capture_default_str();
  app.add_option("--ground-filter-frequency-hz", k.filter_frequency_hz, "Clough-Penzien ff")->capture_default_str();
  app.add_option("--ground-filter-damping", k.filter_damping, "Clough-Penzien zeta_f")->capture_default_str();
  app.add_option("--ground-rms-mps2", k.rms_mps2, "RMS of the stationary acceleration")->capture_default_str();
  app.add_option("--ground-max-frequency-hz", k.max_frequency_hz, "highest synthesised frequency")->capture_default_str();
  app.add_option("--ground-components", k.n_components, "number of harmonics")->capture_default_str();
  app.add_option("--ground-envelope", o.ground_envelope_s,
                 "trapezoidal envelope t1,t2,t3 in s (rise to 1 until t1, hold until t2, fall to 0 at t3; default none)")
      ->delimiter(',')->expected(3);

  app.add_option("--initial-state", o.initial_state,
                 "building (the building file's initial condition) | rest (x0 = 0: for continuous excitation)")
      ->check(CLI::IsMember({"building", "rest"}))->capture_default_str();
  app.add_option("--forces", o.forces,
                 "input (the forces received act) | zero (the inputs are still awaited and answered in lockstep, "
                 "but zero forces act: the uncontrolled run)")
      ->check(CLI::IsMember({"input", "zero"}))->capture_default_str();
}

std::vector<std::shared_ptr<const ExternalLoad>> make_loads(const model::PhModel& model, const LoadOptions& o,
                                                            uint64_t seed) {
  std::vector<std::shared_ptr<const ExternalLoad>> loads;
  if (!o.wind_csv.empty()) loads.push_back(std::make_shared<WindCsvLoad>(model, o.wind_csv));
  if (o.gust) {
    GustOptions g = o.gust_options;
    g.direction = axis(o.gust_direction);
    g.seed = seed;
    loads.push_back(std::make_shared<GustLoad>(model, g));
  }
  if (o.wind_field) {
    WindFieldOptions w = o.wind_field_options;
    w.direction = axis(o.wind_field_direction);
    w.seed = seed;
    loads.push_back(std::make_shared<WindFieldLoad>(model, w));
  }
  if (o.ground != "csv" && !o.ground_csv.empty())
    throw std::invalid_argument("--ground-csv needs --ground csv");
  if (o.ground == "csv") {
    if (o.ground_csv.empty()) throw std::invalid_argument("--ground csv needs --ground-csv FILE");
    loads.push_back(std::make_shared<GroundMotionLoad>(model, axis(o.ground_direction),
                                                       std::make_shared<AccelerogramCsv>(o.ground_csv)));
  } else if (o.ground == "kanai-tajimi" || o.ground == "clough-penzien") {
    KanaiTajimiOptions k = o.ground_options;
    if (o.ground == "kanai-tajimi") k.filter_frequency_hz = 0.0;
    if (!o.ground_envelope_s.empty()) {
      k.envelope_rise_end_s = o.ground_envelope_s.at(0);
      k.envelope_hold_end_s = o.ground_envelope_s.at(1);
      k.envelope_end_s = o.ground_envelope_s.at(2);
    }
    k.seed = seed;
    loads.push_back(std::make_shared<GroundMotionLoad>(model, axis(o.ground_direction),
                                                       std::make_shared<KanaiTajimiGround>(k)));
  } else if (!o.ground_envelope_s.empty()) {
    throw std::invalid_argument("--ground-envelope needs --ground kanai-tajimi or clough-penzien");
  }
  return loads;
}

}  // namespace hil::plant
