#pragma once
// A classic CAN frame as the codec sees it, independent of any socket API.
//
// The codec (actuator_gw/can_codec.hpp) and the cylinder and gateway logic work on this plain value type so
// that they can be tested and fuzzed without SocketCAN; the transport (actuator_gw/socketcan_transport.hpp)
// converts to and from the kernel's struct can_frame. Only classic CAN (up to 8 data bytes) is used.
#include <array>
#include <cstddef>
#include <cstdint>

namespace hil::can {

inline constexpr std::size_t kMaxDataBytes = 8;
inline constexpr uint32_t kMaxStandardId = 0x7FF;

struct CanFrame {
  uint32_t id = 0;        // 11-bit identifier (29-bit when extended)
  bool extended = false;  // 29-bit identifier frame (never used by this protocol)
  bool remote = false;    // remote transmission request (never used by this protocol)
  bool error = false;     // an error frame reported by the controller (id holds the CAN_ERR_* class bits)
  uint8_t dlc = 0;        // number of data bytes, 0..8
  std::array<uint8_t, kMaxDataBytes> data{};

  bool operator==(const CanFrame& other) const = default;
};

// A frame to send on one of a process's interfaces (index into its transport's interface list).
struct OutgoingFrame {
  std::size_t interface_index = 0;
  CanFrame frame;
};

// An acceptance filter on standard (11-bit) data frames, as a CAN controller's or SocketCAN's (CAN_RAW_FILTER):
// a frame passes when (frame.id & mask) == (id & mask). Extended and remote frames never pass a filter; error
// frames are not data frames and are not filtered (the transport's error mask decides about them).
struct CanIdFilter {
  uint32_t id = 0;
  uint32_t mask = kMaxStandardId;
  bool operator==(const CanIdFilter& other) const = default;
};

// Does `frame` pass one of `filters`? (An empty list passes every frame.) The transport leaves this to the
// kernel; the function states the same rule for the tests.
inline bool accepted(const CanFrame& frame, const CanIdFilter* filters, std::size_t count) {
  if (count == 0 || frame.error) return true;
  if (frame.extended || frame.remote) return false;
  for (std::size_t i = 0; i < count; ++i)
    if ((frame.id & filters[i].mask) == (filters[i].id & filters[i].mask)) return true;
  return false;
}

// Nominal number of bits a frame occupies on the wire including worst-case bit stuffing (used for bus load):
// standard frame 47 + 8*dlc bits before stuffing, of which 34 + 8*dlc are subject to stuffing (one stuff bit
// at most per 4 bits after the first); extended frames 67 + 8*dlc, of which 54 + 8*dlc are stuffed.
constexpr uint32_t frame_bits_on_wire(const CanFrame& frame) {
  const uint32_t payload_bits = 8u * (frame.dlc > kMaxDataBytes ? kMaxDataBytes : frame.dlc);
  const uint32_t fixed_bits = frame.extended ? 67u : 47u;
  const uint32_t stuffed_region = (frame.extended ? 54u : 34u) + payload_bits;
  return fixed_bits + payload_bits + (stuffed_region - 1u) / 4u;
}

}  // namespace hil::can
