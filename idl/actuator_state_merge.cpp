#include "idl/actuator_state_merge.hpp"

#include <algorithm>

#include "idl/actuator_status.hpp"

namespace hil::dds {

ActuatorStateMerger::ActuatorStateMerger(std::size_t n_actuators, int64_t partial_timeout_ns)
    : n_(n_actuators), partial_timeout_ns_(partial_timeout_ns), lost_(n_actuators, false) {}

std::size_t ActuatorStateMerger::n_lost() const {
  return static_cast<std::size_t>(std::count(lost_.begin(), lost_.end(), true));
}

bool ActuatorStateMerger::complete(const Pending& p) const {
  for (std::size_t i = 0; i < n_; ++i)
    if (!p.filled[i] && !lost_[i]) return false;
  return true;
}

void ActuatorStateMerger::add(const msg::ActuatorState& s, int64_t now_ns) {
  if (s.status().size() != n_ || s.force_N().size() != n_ || s.stroke_m().size() != n_) return;  // unchecked
  const uint64_t stamp = s.stamp_ns();
  Event back{Event::Kind::kBack, stamp, {}};
  for (std::size_t i = 0; i < n_; ++i)
    if (!actuator_status_not_carried(s.status()[i]) && lost_[i]) {
      lost_[i] = false;
      back.actuators.push_back(i);
    }
  if (!back.actuators.empty()) events_.push_back(std::move(back));
  if (last_out_ && stamp <= *last_out_) {
    ++late_;
    return;
  }
  auto it = pending_.find(stamp);
  if (it == pending_.end()) {
    Pending p;
    p.state.stamp_ns(stamp);
    p.state.seq(s.seq());
    p.state.force_N(std::vector<double>(n_, 0.0));
    p.state.stroke_m(std::vector<double>(n_, 0.0));
    p.state.status(std::vector<uint8_t>(n_, kStatusNotCarried));
    p.filled.assign(n_, false);
    p.first_ns = now_ns;
    it = pending_.emplace(stamp, std::move(p)).first;
  }
  Pending& p = it->second;
  p.state.seq(std::max(p.state.seq(), s.seq()));
  Event conflict{Event::Kind::kConflict, stamp, {}};
  for (std::size_t i = 0; i < n_; ++i) {
    if (actuator_status_not_carried(s.status()[i])) continue;
    if (p.filled[i]) {
      if (p.state.force_N()[i] != s.force_N()[i] || p.state.stroke_m()[i] != s.stroke_m()[i] ||
          p.state.status()[i] != s.status()[i])
        conflict.actuators.push_back(i);
      continue;
    }
    p.filled[i] = true;
    p.state.force_N()[i] = s.force_N()[i];
    p.state.stroke_m()[i] = s.stroke_m()[i];
    p.state.status()[i] = s.status()[i];
  }
  if (!conflict.actuators.empty()) {
    ++conflicts_;
    events_.push_back(std::move(conflict));
  }
  while (pending_.size() > kMaxPending) hand_out(pending_.begin());
}

void ActuatorStateMerger::hand_out(std::map<uint64_t, Pending>::iterator it) {
  Pending& p = it->second;
  Event lost{Event::Kind::kLost, it->first, {}};
  for (std::size_t i = 0; i < n_; ++i)
    if (!p.filled[i] && !lost_[i]) {
      lost_[i] = true;
      lost.actuators.push_back(i);
    }
  if (!lost.actuators.empty()) events_.push_back(std::move(lost));
  last_out_ = it->first;
  out_.push_back(std::move(p.state));
  pending_.erase(it);
}

std::vector<msg::ActuatorState> ActuatorStateMerger::ready(int64_t now_ns) {
  // The newest pending stamp that is complete or past its timeout; it and everything older go out.
  auto last = pending_.end();
  for (auto it = pending_.begin(); it != pending_.end(); ++it)
    if (complete(it->second) || now_ns - it->second.first_ns >= partial_timeout_ns_) last = it;
  if (last != pending_.end()) {
    const uint64_t until = last->first;
    while (!pending_.empty() && pending_.begin()->first <= until) hand_out(pending_.begin());
  }
  std::vector<msg::ActuatorState> out;
  out.swap(out_);
  return out;
}

std::optional<int64_t> ActuatorStateMerger::next_deadline_ns() const {
  std::optional<int64_t> d;
  for (const auto& [stamp, p] : pending_) {
    const int64_t t = p.first_ns + partial_timeout_ns_;
    if (!d || t < *d) d = t;
  }
  return d;
}

std::vector<ActuatorStateMerger::Event> ActuatorStateMerger::take_events() {
  std::vector<Event> e;
  e.swap(events_);
  return e;
}

}  // namespace hil::dds
