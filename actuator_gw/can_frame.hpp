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
