#include "actuator_gw/sync_phase_lock.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace hil::can {

SyncPhaseLock::SyncPhaseLock(int64_t period_ns, SyncPhaseLockOptions options) : period_(period_ns), o_(options) {
  if (period_ns <= 0) throw std::invalid_argument("SyncPhaseLock: period must be > 0 ns");
  if (o_.margin_ns < 0 || 2 * o_.margin_ns >= period_ns)
    throw std::invalid_argument("SyncPhaseLock: margin must be in [0, period / 2)");
  if (!(o_.miss_fraction >= 0.0 && o_.miss_fraction < 1.0))
    throw std::invalid_argument("SyncPhaseLock: miss_fraction must be in [0, 1)");
  if (o_.window == 0) throw std::invalid_argument("SyncPhaseLock: window must be > 0");
  if (o_.max_slew_ns <= 0 || 2 * o_.max_slew_ns >= period_ns)
    throw std::invalid_argument("SyncPhaseLock: max_slew must be in (0, period / 2)");
  if (o_.deadband_ns < 0) throw std::invalid_argument("SyncPhaseLock: deadband must be >= 0");
}

int64_t SyncPhaseLock::wrap(int64_t v) const {
  int64_t r = v % period_;
  if (r < 0) r += period_;                   // [0, T)
  return 2 * r > period_ ? r - period_ : r;  // (-T/2, T/2]
}

void SyncPhaseLock::on_command(int64_t arrival_ns, int64_t next_sync_ns) {
  offsets_.push_back(wrap(next_sync_ns - arrival_ns - o_.margin_ns));
  while (offsets_.size() > o_.window) offsets_.pop_front();
}

int64_t SyncPhaseLock::correction() {
  if (offsets_.empty()) return 0;
  std::vector<int64_t> v(offsets_.begin(), offsets_.end());
  // The miss_fraction quantile of (lead - margin): moving the grid earlier by it leaves that fraction of the
  // commands with less than the margin (a negative quantile: the grid moves later).
  const auto k = static_cast<std::size_t>(std::floor(o_.miss_fraction * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  const int64_t q = v[k];
  if (std::abs(q) < o_.deadband_ns) return 0;
  const int64_t move = -std::clamp(q, -o_.max_slew_ns, o_.max_slew_ns);
  for (auto& off : offsets_) off = wrap(off + move);
  ++moves_;
  moved_ns_ += move;
  return move;
}

int64_t SyncPhaseLock::median_lead_ns() const {
  if (offsets_.empty()) return 0;
  std::vector<int64_t> v(offsets_.begin(), offsets_.end());
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2] + o_.margin_ns;
}

}  // namespace hil::can
