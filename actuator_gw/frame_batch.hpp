#pragma once
// The frames one loop iteration produces, collected per interface in the order they were added, so that a
// process sends them with one sendmmsg() per interface per iteration (docs/actuator_gw.md, "Timing").
//
// In the user-mode-linux guest every system call costs about 100 us, so a write per frame (or a sendmmsg per
// reaction) eats the control period; actuator_gw and cylinder_sim add every frame of an iteration (reactions
// to received frames, commands, link checks, the tick; answers, heartbeats, fault frames) to one FrameBatch
// and flush it once at the end of the iteration. Pure: no sockets; the send function is the caller's.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "actuator_gw/can_frame.hpp"

namespace hil::can {

class FrameBatch final {
 public:
  struct FlushResult {
    std::size_t calls = 0;    // send() calls made: one per interface that had frames
    std::size_t sent = 0;     // frames the send function reported as sent
    std::size_t dropped = 0;  // frames it did not send (they are dropped, never kept for later)
  };

  explicit FrameBatch(std::size_t interfaces);

  std::size_t interfaces() const { return frames_.size(); }
  // Appends to the interface's frames; throws std::out_of_range for an unknown interface.
  void add(std::size_t interface_index, const CanFrame& frame);
  void add(std::size_t interface_index, const std::vector<CanFrame>& frames);
  // Frames tagged with their interface (OutgoingFrame of gateway.hpp: interface_index, frame).
  void add(const std::vector<OutgoingFrame>& frames);

  const std::vector<CanFrame>& frames(std::size_t interface_index) const { return frames_.at(interface_index); }
  std::size_t size() const;  // frames on all interfaces
  bool empty() const { return size() == 0; }
  // The most frames one flush held for this interface so far (what its tx queue must take at once).
  std::size_t peak(std::size_t interface_index) const { return peak_.at(interface_index); }

  // Calls send(interface_index, frames) -> number sent, once per interface that has frames, in interface
  // order, each with that interface's frames in the order they were added; then clears (capacity is kept).
  // Frames not sent are counted as dropped and forgotten: nothing stale is ever sent later.
  template <class Send>
  FlushResult flush(Send&& send) {
    FlushResult r;
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      auto& f = frames_[i];
      if (f.empty()) continue;
      if (f.size() > peak_[i]) peak_[i] = f.size();
      const std::size_t n = static_cast<std::size_t>(send(i, static_cast<const std::vector<CanFrame>&>(f)));
      ++r.calls;
      r.sent += n < f.size() ? n : f.size();
      r.dropped += n < f.size() ? f.size() - n : 0;
      f.clear();
    }
    return r;
  }
  void clear();

 private:
  std::vector<std::vector<CanFrame>> frames_;
  std::vector<std::size_t> peak_;
};

}  // namespace hil::can
