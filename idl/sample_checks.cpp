#include "idl/sample_checks.hpp"

#include <cmath>
#include <sstream>

namespace hil::dds {
namespace {

template <typename... Parts>
std::string cat(const Parts&... parts) {
  std::ostringstream s;
  s.precision(12);
  (s << ... << parts);
  return s.str();
}

std::optional<std::string> check_length(const char* field, std::size_t have, std::size_t want) {
  if (have == want) return std::nullopt;
  return cat(field, ": length ", have, ", expected ", want);
}

std::optional<std::string> check_finite(const char* field, std::span<const double> v) {
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) return cat(field, "[", i, "] = ", v[i], " is not finite");
  return std::nullopt;
}

// A name: not empty, no control characters (an embedded NUL would not survive a round trip).
std::optional<std::string> check_name(const char* field, const std::string& text) {
  if (text.empty()) return cat(field, " is empty");
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) return cat(field, ": control character 0x", std::hex, unsigned{c}, std::dec, " at ", i);
  }
  return std::nullopt;
}

}  // namespace

std::optional<std::string> check_force_vector(std::span<const double> force_N, std::span<const double> force_max_N,
                                              double limit_tolerance) {
  if (auto e = check_length("force_N", force_N.size(), force_max_N.size())) return e;
  if (auto e = check_finite("force_N", force_N)) return e;
  for (std::size_t i = 0; i < force_N.size(); ++i) {
    const double bound = force_max_N[i] * (1.0 + limit_tolerance);
    if (std::abs(force_N[i]) > bound) return cat("force_N[", i, "] = ", force_N[i], " N beyond the limit ", bound, " N");
  }
  return std::nullopt;
}

std::optional<std::string> check_actuator_command(const msg::ActuatorCommand& c, std::span<const double> force_max_N,
                                                  double limit_tolerance) {
  if (auto e = check_force_vector(c.force_N(), force_max_N, limit_tolerance)) return e;
  if (c.valid_until_ns() < c.stamp_ns())
    return cat("valid_until_ns ", c.valid_until_ns(), " is before stamp_ns ", c.stamp_ns());
  const auto& plan = c.plan_force_N();
  if (plan.empty()) {
    if (c.plan_step_ns() != 0) return cat("plan_step_ns ", c.plan_step_ns(), " without a plan (plan_force_N empty)");
    return std::nullopt;
  }
  const std::size_t n = c.force_N().size();
  if (n == 0 || plan.size() % n != 0)
    return cat("plan_force_N has ", plan.size(), " entries, not a multiple of force_N's ", n);
  if (plan.size() / n > kMaxPlanRows) return cat("plan_force_N has ", plan.size() / n, " rows, more than ", kMaxPlanRows);
  if (c.plan_step_ns() == 0) return cat("plan_step_ns is 0 with a plan of ", plan.size() / n, " rows");
  for (std::size_t r = 0; r < plan.size() / n; ++r)
    if (auto e = check_force_vector(std::span<const double>(plan).subspan(r * n, n), force_max_N, limit_tolerance))
      return cat("plan_force_N row ", r, ": ", *e);
  return std::nullopt;
}

std::optional<std::string> check_actuator_state(const msg::ActuatorState& s, std::size_t n_actuators) {
  if (auto e = check_length("force_N", s.force_N().size(), n_actuators)) return e;
  if (auto e = check_length("stroke_m", s.stroke_m().size(), n_actuators)) return e;
  if (auto e = check_length("status", s.status().size(), n_actuators)) return e;
  if (auto e = check_finite("force_N", s.force_N())) return e;
  if (auto e = check_finite("stroke_m", s.stroke_m())) return e;
  std::size_t carried = 0;
  for (std::size_t i = 0; i < n_actuators; ++i) {
    const unsigned st = s.status()[i];
    if ((st & kStatusDeviceStateMask) > kMaxDeviceState || (st & kStatusReservedBits) != 0)
      return cat("status[", i, "] = 0x", std::hex, st, " is not a valid status byte");
    if (!actuator_status_not_carried(static_cast<uint8_t>(st))) {
      ++carried;
      continue;
    }
    if (st != kStatusNotCarried || s.force_N()[i] != 0.0 || s.stroke_m()[i] != 0.0)
      return cat("status[", i, "] = 0x", std::hex, st, std::dec, " (not carried) with force ", s.force_N()[i],
                 " N and stroke ", s.stroke_m()[i], " m: a cylinder not carried is exactly 0x08, 0 N, 0 m");
  }
  if (n_actuators > 0 && carried == 0) return std::string("no cylinder carried (every status is 0x08, not carried)");
  return std::nullopt;
}

std::optional<std::string> check_state_vector(std::span<const double> x, std::size_t n_state) {
  if (auto e = check_length("x", x.size(), n_state)) return e;
  return check_finite("x", x);
}

std::optional<std::string> check_state_estimate(const msg::StateEstimate& s, std::size_t n_state) {
  if (auto e = check_state_vector(s.x(), n_state)) return e;
  if (!s.std_dev().empty()) {
    if (auto e = check_length("std_dev", s.std_dev().size(), n_state)) return e;
    for (std::size_t i = 0; i < n_state; ++i)
      if (!(std::isfinite(s.std_dev()[i]) && s.std_dev()[i] >= 0.0))
        return cat("std_dev[", i, "] = ", s.std_dev()[i], " is not a finite value >= 0");
  }
  return std::nullopt;
}

std::optional<std::string> check_sensor_frame(const msg::SensorFrame& f, std::size_t n_sensors) {
  if (auto e = check_length("values", f.values().size(), n_sensors)) return e;
  if (!f.valid().empty())
    if (auto e = check_length("valid", f.valid().size(), n_sensors)) return e;
  for (std::size_t i = 0; i < n_sensors; ++i) {
    const bool flagged_valid = f.valid().empty() || f.valid()[i];
    if (flagged_valid && !std::isfinite(f.values()[i]))
      return cat("values[", i, "] = ", f.values()[i], " is flagged valid but not finite");
  }
  return std::nullopt;
}

std::optional<std::string> check_model_info(const msg::ModelInfo& m) {
  if (m.n_state() != 2 * static_cast<uint64_t>(m.n_dof()))
    return cat("n_state ", m.n_state(), " is not 2 n_dof = ", 2 * static_cast<uint64_t>(m.n_dof()));
  if (auto e = check_length("actuator_names", m.actuator_names().size(), m.n_actuators())) return e;
  if (auto e = check_length("force_max_N", m.force_max_N().size(), m.n_actuators())) return e;
  if (auto e = check_length("sensor_names", m.sensor_names().size(), m.n_sensors())) return e;
  for (std::size_t i = 0; i < m.force_max_N().size(); ++i)
    if (!(std::isfinite(m.force_max_N()[i]) && m.force_max_N()[i] > 0.0))
      return cat("force_max_N[", i, "] = ", m.force_max_N()[i], " is not a finite value > 0");
  if (!(std::isfinite(m.control_period_s()) && m.control_period_s() > 0.0))
    return cat("control_period_s = ", m.control_period_s(), " is not a finite value > 0");
  if (!(std::isfinite(m.sensor_period_s()) && m.sensor_period_s() > 0.0))
    return cat("sensor_period_s = ", m.sensor_period_s(), " is not a finite value > 0");
  return std::nullopt;
}

std::optional<std::string> check_model_info_matches(const msg::ModelInfo& info, const std::string& own_matrix_hash,
                                                    std::size_t own_n_state, std::size_t own_n_actuators,
                                                    long own_n_sensors) {
  if (auto e = check_model_info(info)) return "model/info is malformed: " + *e;
  std::string what;
  if (info.n_state() != own_n_state) what = cat("n_state ", info.n_state(), " vs ", own_n_state);
  else if (info.n_actuators() != own_n_actuators) what = cat("n_actuators ", info.n_actuators(), " vs ", own_n_actuators);
  else if (own_n_sensors >= 0 && info.n_sensors() != static_cast<unsigned long>(own_n_sensors))
    what = cat("n_sensors ", info.n_sensors(), " vs ", own_n_sensors);
  else if (info.matrix_hash() != own_matrix_hash) what = cat("matrix hash ", info.matrix_hash(), " vs ", own_matrix_hash);
  if (what.empty()) return std::nullopt;
  return cat("the plant's model/info (building '", info.building_name(), "') differs from this process's model: ",
             what, " (plant vs here); start every process with the same building file");
}

std::optional<std::string> check_fault_command(const msg::FaultCommand& f) {
  if (auto e = check_name("target", f.target())) return e;
  if (auto e = check_name("kind", f.kind())) return e;
  if (auto e = check_finite("parameters", f.parameters())) return e;
  if (!(std::isfinite(f.duration_s()) && f.duration_s() >= 0.0))
    return cat("duration_s = ", f.duration_s(), " is not a finite value >= 0");
  return std::nullopt;
}

}  // namespace hil::dds
