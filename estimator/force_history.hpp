#pragma once
// The known inputs of the estimator: the force history from one topic (actuators/state or mpc/command).
// input_before(stamp, tick) is the input over the sensor interval that ends at `stamp`: the latest sample
// stamped strictly before `stamp`, or zero when that sample is a command that expired before `tick_ns`, the
// control tick of the interval (plant_sim then applies zero forces; hil::dds::command_expired).
#include <cstdint>
#include <deque>
#include <vector>

#include <Eigen/Dense>

#include "idl/sample_checks.hpp"

namespace hil::estimator {

class ForceHistory {
 public:
  static constexpr std::size_t kCapacity = 64;  // samples kept (the newest)

  void add(uint64_t stamp_ns, const std::vector<double>& f, uint64_t valid_until_ns = 0) {
    samples_.push_back({stamp_ns, valid_until_ns,
                        Eigen::Map<const Eigen::VectorXd>(f.data(), static_cast<Eigen::Index>(f.size()))});
    while (samples_.size() > kCapacity) samples_.pop_front();
  }
  bool empty() const { return samples_.empty(); }
  // Stamp of the newest sample (0 when there is none).
  uint64_t latest_stamp_ns() const { return samples_.empty() ? 0 : samples_.back().stamp_ns; }
  Eigen::VectorXd input_before(uint64_t stamp_ns, uint64_t tick_ns, int n_inputs) const {
    for (auto it = samples_.rbegin(); it != samples_.rend(); ++it) {
      if (it->stamp_ns >= stamp_ns) continue;
      if (hil::dds::command_expired(it->valid_until_ns, tick_ns)) break;
      return it->force_N;
    }
    return Eigen::VectorXd::Zero(n_inputs);
  }

 private:
  struct Sample {
    uint64_t stamp_ns = 0;
    uint64_t valid_until_ns = 0;  // 0: no expiry (actuators/state)
    Eigen::VectorXd force_N;
  };
  std::deque<Sample> samples_;
};

}  // namespace hil::estimator
