#pragma once
// SensorModel: what the estimator sees of the plant. Noise-free readings are C x (the building's sensor
// output matrix, model/building.hpp); to each the model adds seeded white Gaussian noise of the sensor's
// noise_std, then the faults active at that time. Deterministic: the same seed, state sequence and fault
// commands give bit-identical frames (plant_sim/random.hpp; faults draw from their own stream, so
// injecting one does not change the noise of the other sensors).
//
// Faults arrive as hil::msg::FaultCommand on system/fault (docs/plant_sim.md, "Fault kinds"):
//   target     "plant_sim" or "plant_sim:*" (every sensor), "plant_sim:<sensor name>", or "plant_sim:#<i>"
//              (0-based sensor index); commands whose target does not start with "plant_sim" are not for us.
//   kind       sensor_bias    parameters [bias]                 reading += bias (sensor's SI unit)
//              sensor_dropout parameters [] or [probability]    reading invalid (valid = false, value NaN)
//                                                               with that probability per sample (default 1)
//              sensor_spike   parameters [amplitude, probability]  reading += +-amplitude (random sign) with
//                                                               that probability per sample
//              sensor_stuck   parameters []                     reading frozen at its value when the fault began
//              clear          parameters []                     removes every fault on the target (a stamp in the
//                                                               future: every fault on it ends then)
//   stamp_ns   simulation time the fault begins (a stamp in the past means: now);
//   duration_s the fault ends at begin + duration_s; <= 0 means until cleared.
// apply() validates a command and returns an error text for a bad one (unknown kind or sensor, wrong
// number of parameters, non-finite or out-of-range values); a bad command changes nothing.
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "idl/hil_types.h"
#include "model/ph_model.hpp"
#include "plant_sim/random.hpp"

namespace hil::plant {

enum class SensorFaultKind { kBias, kDropout, kSpike, kStuck };
const char* sensor_fault_kind_name(SensorFaultKind kind);

struct SensorFault {
  SensorFaultKind kind = SensorFaultKind::kBias;
  double begin_s = 0.0;
  double end_s = std::numeric_limits<double>::infinity();
  double value = 0.0;        // bias, or spike amplitude
  double probability = 1.0;  // dropout, spike
  double stuck_value = std::numeric_limits<double>::quiet_NaN();  // filled at the first stuck sample
};

class SensorModel final {
 public:
  // names and noise_std per sensor (n_sensors); seed for the noise; the fault stream uses a derived seed.
  SensorModel(std::vector<std::string> names, Eigen::VectorXd noise_std, uint64_t seed);
  static SensorModel from_model(const model::PhModel& model, uint64_t seed);

  int n_sensors() const { return static_cast<int>(names_.size()); }
  const std::vector<std::string>& names() const { return names_; }

  // Applies a fault command at simulation time now_s. Returns std::nullopt when applied or not addressed to
  // plant_sim; an error text when it is addressed to us but invalid. `applied` (if given) is set to true
  // only when the command changed something.
  std::optional<std::string> apply(const hil::msg::FaultCommand& command, double now_s, bool* applied = nullptr);
  // Number of faults currently configured (active or scheduled).
  int n_faults() const;

  // One frame at time t_s from the noise-free readings (n_sensors).
  void sample(double t_s, const Eigen::VectorXd& clean, std::vector<double>& values, std::vector<bool>& valid);

 private:
  std::vector<std::string> names_;
  Eigen::VectorXd noise_std_;
  Random noise_rng_;
  Random fault_rng_;
  std::vector<std::vector<SensorFault>> faults_;  // per sensor
};

}  // namespace hil::plant
