#include "plant_sim/sensors.hpp"

#include <cmath>
#include <stdexcept>

namespace hil::plant {

namespace {
constexpr std::string_view kTargetPrefix = "plant_sim";
// The fault stream's seed differs from the noise stream's by a fixed odd constant (golden ratio).
constexpr uint64_t kFaultSeedOffset = 0x9e3779b97f4a7c15ULL;
}  // namespace

const char* sensor_fault_kind_name(SensorFaultKind kind) {
  switch (kind) {
    case SensorFaultKind::kBias: return "sensor_bias";
    case SensorFaultKind::kDropout: return "sensor_dropout";
    case SensorFaultKind::kSpike: return "sensor_spike";
    case SensorFaultKind::kStuck: return "sensor_stuck";
  }
  return "?";
}

SensorModel::SensorModel(std::vector<std::string> names, Eigen::VectorXd noise_std, uint64_t seed)
    : names_(std::move(names)), noise_std_(std::move(noise_std)), noise_rng_(seed),
      fault_rng_(seed + kFaultSeedOffset), faults_(names_.size()) {
  if (noise_std_.size() != static_cast<int>(names_.size()))
    throw std::invalid_argument("SensorModel: one noise_std per sensor is needed");
  for (int i = 0; i < noise_std_.size(); ++i)
    if (!(noise_std_[i] >= 0.0) || !std::isfinite(noise_std_[i]))
      throw std::invalid_argument("SensorModel: sensor '" + names_[i] + "' has a negative or non-finite noise_std");
}

SensorModel SensorModel::from_model(const model::PhModel& model, uint64_t seed) {
  std::vector<std::string> names;
  Eigen::VectorXd noise(model.n_sensors());
  for (int i = 0; i < model.n_sensors(); ++i) {
    if (i < static_cast<int>(model.sensors.size())) {
      names.push_back(model.sensors[i].name);
      noise[i] = model.sensors[i].noise_std;
    } else {
      names.push_back("sensor" + std::to_string(i));
      noise[i] = 0.0;
    }
  }
  return SensorModel(std::move(names), std::move(noise), seed);
}

int SensorModel::n_faults() const {
  int n = 0;
  for (const auto& f : faults_) n += static_cast<int>(f.size());
  return n;
}

std::optional<std::string> SensorModel::apply(const hil::msg::FaultCommand& command, double now_s, bool* applied) {
  if (applied) *applied = false;
  const std::string& target = command.target();
  if (target.compare(0, kTargetPrefix.size(), kTargetPrefix) != 0) return std::nullopt;
  std::string rest = target.substr(kTargetPrefix.size());
  if (!rest.empty() && rest[0] != ':') return std::nullopt;  // e.g. "plant_simulator": not us
  if (!rest.empty()) rest = rest.substr(1);

  std::vector<int> sensors;
  if (rest.empty() || rest == "*") {
    for (int i = 0; i < n_sensors(); ++i) sensors.push_back(i);
  } else if (rest[0] == '#') {
    int index = -1;
    try { index = std::stoi(rest.substr(1)); } catch (...) {}
    if (index < 0 || index >= n_sensors())
      return "fault target '" + target + "': sensor index out of range 0.." + std::to_string(n_sensors() - 1);
    sensors.push_back(index);
  } else {
    for (int i = 0; i < n_sensors(); ++i)
      if (names_[i] == rest) sensors.push_back(i);
    if (sensors.empty()) return "fault target '" + target + "': no sensor named '" + rest + "'";
  }

  const auto& p = command.parameters();
  for (double v : p)
    if (!std::isfinite(v)) return "fault '" + command.kind() + "': parameters must be finite";
  const double stamp_s = static_cast<double>(command.stamp_ns()) / 1e9;  // rounded as the frames' times (to_s)
  if (command.kind() == "clear") {
    if (!p.empty()) return "fault 'clear' takes no parameters, got " + std::to_string(p.size());
    for (int i : sensors) {
      auto& list = faults_[i];
      if (stamp_s <= now_s) {
        list.clear();
        continue;
      }
      // Scheduled: at stamp_s every fault on the sensor ends (one that would begin later is dropped).
      std::erase_if(list, [&](const SensorFault& f) { return f.begin_s >= stamp_s; });
      for (auto& f : list) f.end_s = std::min(f.end_s, stamp_s);
    }
    if (applied) *applied = true;
    return std::nullopt;
  }

  SensorFault fault;
  fault.begin_s = std::max(stamp_s, now_s);
  if (command.duration_s() > 0.0) fault.end_s = fault.begin_s + command.duration_s();
  const std::string& kind = command.kind();
  if (kind == "sensor_bias") {
    if (p.size() != 1) return "fault 'sensor_bias' needs 1 parameter [bias], got " + std::to_string(p.size());
    fault.kind = SensorFaultKind::kBias;
    fault.value = p[0];
  } else if (kind == "sensor_dropout") {
    if (p.size() > 1) return "fault 'sensor_dropout' takes [] or [probability], got " + std::to_string(p.size());
    fault.kind = SensorFaultKind::kDropout;
    fault.probability = p.empty() ? 1.0 : p[0];
  } else if (kind == "sensor_spike") {
    if (p.size() != 2)
      return "fault 'sensor_spike' needs 2 parameters [amplitude, probability], got " + std::to_string(p.size());
    fault.kind = SensorFaultKind::kSpike;
    fault.value = p[0];
    fault.probability = p[1];
  } else if (kind == "sensor_stuck") {
    if (!p.empty()) return "fault 'sensor_stuck' takes no parameters";
    fault.kind = SensorFaultKind::kStuck;
  } else {
    return "fault kind '" + kind + "' is unknown to plant_sim (sensor_bias, sensor_dropout, sensor_spike, "
           "sensor_stuck, clear)";
  }
  if (!(fault.probability >= 0.0 && fault.probability <= 1.0))
    return "fault '" + kind + "': probability must be in [0, 1]";
  for (int i : sensors) faults_[i].push_back(fault);
  if (applied) *applied = true;
  return std::nullopt;
}

void SensorModel::sample(double t_s, const Eigen::VectorXd& clean, std::vector<double>& values,
                         std::vector<bool>& valid) {
  const int n = n_sensors();
  if (clean.size() != n) throw std::invalid_argument("SensorModel::sample: need one clean reading per sensor");
  values.resize(n);
  valid.assign(n, true);
  for (int i = 0; i < n; ++i) {
    // The noise draw happens for every sensor and sample, faulty or not, so the noise sequence is fixed.
    double v = clean[i] + noise_std_[i] * noise_rng_.normal();
    bool ok = true;
    for (auto& f : faults_[i]) {
      if (t_s < f.begin_s || t_s >= f.end_s) continue;
      switch (f.kind) {
        case SensorFaultKind::kBias: v += f.value; break;
        case SensorFaultKind::kDropout:
          if (fault_rng_.uniform() < f.probability) ok = false;
          break;
        case SensorFaultKind::kSpike:
          if (fault_rng_.uniform() < f.probability) v += (fault_rng_.uniform() < 0.5 ? -f.value : f.value);
          break;
        case SensorFaultKind::kStuck:
          if (std::isnan(f.stuck_value)) f.stuck_value = v;
          v = f.stuck_value;
          break;
      }
    }
    values[i] = ok ? v : std::numeric_limits<double>::quiet_NaN();
    valid[i] = ok;
  }
  // Drop faults that have ended.
  for (auto& list : faults_)
    std::erase_if(list, [&](const SensorFault& f) { return t_s >= f.end_s; });
}

}  // namespace hil::plant
