#include "actuator_gw/frame_batch.hpp"

#include <stdexcept>
#include <string>

namespace hil::can {

FrameBatch::FrameBatch(std::size_t interfaces) : frames_(interfaces), peak_(interfaces, 0) {}

void FrameBatch::add(std::size_t interface_index, const CanFrame& frame) {
  if (interface_index >= frames_.size())
    throw std::out_of_range("FrameBatch: interface " + std::to_string(interface_index) + " of " +
                            std::to_string(frames_.size()));
  frames_[interface_index].push_back(frame);
}

void FrameBatch::add(std::size_t interface_index, const std::vector<CanFrame>& frames) {
  for (const auto& f : frames) add(interface_index, f);
}

void FrameBatch::add(const std::vector<OutgoingFrame>& frames) {
  for (const auto& o : frames) add(o.interface_index, o.frame);
}

std::size_t FrameBatch::size() const {
  std::size_t n = 0;
  for (const auto& f : frames_) n += f.size();
  return n;
}

void FrameBatch::clear() {
  for (auto& f : frames_) f.clear();
}

}  // namespace hil::can
