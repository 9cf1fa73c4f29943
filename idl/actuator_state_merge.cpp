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

NewestActuatorState::NewestActuatorState(std::size_t n_actuators, int64_t stale_timeout_ns)
    : n_(n_actuators), stale_timeout_ns_(stale_timeout_ns), stamp_(n_actuators, 0), seen_ns_(n_actuators, -1),
      lost_(n_actuators, false) {
  state_.force_N(std::vector<double>(n_, 0.0));
  state_.stroke_m(std::vector<double>(n_, 0.0));
  state_.status(std::vector<uint8_t>(n_, kStatusNotCarried));
}

void NewestActuatorState::add(const msg::ActuatorState& s, int64_t now_ns) {
  if (s.status().size() != n_ || s.force_N().size() != n_ || s.stroke_m().size() != n_) return;  // unchecked
  ActuatorStateMerger::Event back{ActuatorStateMerger::Event::Kind::kBack, s.stamp_ns(), {}};
  bool any = false;
  for (std::size_t i = 0; i < n_; ++i) {
    if (actuator_status_not_carried(s.status()[i])) continue;
    if (seen_ns_[i] >= 0 && s.stamp_ns() < stamp_[i]) {
      ++late_;
      continue;
    }
    if (lost_[i]) {
      lost_[i] = false;
      back.actuators.push_back(i);
    }
    stamp_[i] = s.stamp_ns();
    seen_ns_[i] = now_ns;
    state_.force_N()[i] = s.force_N()[i];
    state_.stroke_m()[i] = s.stroke_m()[i];
    state_.status()[i] = s.status()[i];
    any = true;
  }
  if (!back.actuators.empty()) events_.push_back(std::move(back));
  if (!any) return;
  if (s.stamp_ns() >= state_.stamp_ns()) {
    state_.stamp_ns(s.stamp_ns());
    state_.seq(s.seq());
  }
  changed_ = true;
}

void NewestActuatorState::expire(int64_t now_ns) {
  ActuatorStateMerger::Event lost{ActuatorStateMerger::Event::Kind::kLost, state_.stamp_ns(), {}};
  for (std::size_t i = 0; i < n_; ++i) {
    if (lost_[i] || seen_ns_[i] < 0 || now_ns - seen_ns_[i] < stale_timeout_ns_) continue;
    lost_[i] = true;
    state_.force_N()[i] = 0.0;
    state_.stroke_m()[i] = 0.0;
    state_.status()[i] = kStatusNotCarried;
    lost.actuators.push_back(i);
  }
  if (!lost.actuators.empty()) {
    events_.push_back(std::move(lost));
    changed_ = true;
  }
}

std::optional<msg::ActuatorState> NewestActuatorState::take(int64_t now_ns) {
  expire(now_ns);
  if (!changed_) return std::nullopt;
  changed_ = false;
  return state_;
}

std::optional<int64_t> NewestActuatorState::next_deadline_ns() const {
  std::optional<int64_t> d;
  for (std::size_t i = 0; i < n_; ++i) {
    if (lost_[i] || seen_ns_[i] < 0) continue;
    const int64_t t = seen_ns_[i] + stale_timeout_ns_;
    if (!d || t < *d) d = t;
  }
  return d;
}

std::vector<ActuatorStateMerger::Event> NewestActuatorState::take_events() {
  std::vector<ActuatorStateMerger::Event> e;
  e.swap(events_);
  return e;
}

PartialStateMerge::PartialStateMerge(std::size_t n_actuators, int64_t timeout_ns, By by) {
  if (by == By::kStamp)
    by_stamp_.emplace(n_actuators, timeout_ns);
  else
    by_cylinder_.emplace(n_actuators, timeout_ns);
}

void PartialStateMerge::add(const msg::ActuatorState& sample, int64_t now_ns) {
  if (by_stamp_)
    by_stamp_->add(sample, now_ns);
  else
    by_cylinder_->add(sample, now_ns);
}

std::vector<msg::ActuatorState> PartialStateMerge::ready(int64_t now_ns) {
  if (by_stamp_) return by_stamp_->ready(now_ns);
  std::vector<msg::ActuatorState> out;
  if (auto s = by_cylinder_->take(now_ns)) out.push_back(std::move(*s));
  return out;
}

std::optional<int64_t> PartialStateMerge::next_deadline_ns() const {
  return by_stamp_ ? by_stamp_->next_deadline_ns() : by_cylinder_->next_deadline_ns();
}

std::vector<ActuatorStateMerger::Event> PartialStateMerge::take_events() {
  return by_stamp_ ? by_stamp_->take_events() : by_cylinder_->take_events();
}

}  // namespace hil::dds
