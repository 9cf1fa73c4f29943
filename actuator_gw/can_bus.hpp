#pragma once
// CanBus: the CAN side of a loop as a port (docs/actuator_gw.md, "Code"): several interfaces, frames in with
// their receive time, frames out in batches, the link state and the send counters. SocketCanTransport
// (actuator_gw/socketcan_transport.hpp) is the real one; the loops' unit tests
// (tests/actuator_gw/gateway_loop_test.cpp, tests/actuator_gw/cylinder_sim_loop_test.cpp) plug in an
// in-process bus with simulated nodes.
// Header only, pure: the types and the interface, no sockets.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "actuator_gw/can_frame.hpp"

namespace hil::can {

struct ReceivedFrame {
  std::size_t interface_index = 0;
  CanFrame frame;
  int64_t rx_stamp_ns = 0;  // kernel receive time, CLOCK_REALTIME; 0 if the kernel gave none
};

// A transport-level problem on one interface (a failed send, a socket error, a vanished interface).
struct TransportError {
  std::size_t interface_index = 0;
  int errno_value = 0;
  std::string text;
};

// Send counters of one interface since the transport was made (frames, not calls).
struct TxStats {
  uint64_t sent = 0;
  uint64_t dropped_enobufs = 0;  // tx queue full (ENOBUFS)
  uint64_t dropped_eagain = 0;   // socket send buffer full (EAGAIN / EWOULDBLOCK)
  uint64_t dropped_other = 0;    // any other send failure (ENETDOWN, ENODEV, interface not open, ...)
  uint64_t failed_calls = 0;     // send calls that dropped at least one frame
  int last_errno = 0;
  uint64_t dropped() const { return dropped_enobufs + dropped_eagain + dropped_other; }
};

// The tx queue of one interface as found and left at open (-1: unknown, the ioctl failed).
struct TxQueueInfo {
  int txqueuelen_at_open = -1;
  int txqueuelen = -1;
  bool raised = false;     // SIOCSIFTXQLEN raised it to SocketCanTransport::Options::min_txqueuelen
  bool too_short = false;  // below min_txqueuelen and could not be raised
};

// The calls a loop makes on its bus; SocketCanTransport documents each one's meaning on real sockets.
// Interfaces are numbered 0 .. size() - 1 in the order the bus was opened with.
class CanBus {
 public:
  virtual ~CanBus() = default;
  virtual std::size_t size() const = 0;
  virtual const std::string& interface_name(std::size_t index) const = 0;
  // Waits up to timeout_ns (0: do not wait) for frames on any interface (or a wake-up) and returns all that
  // are ready; socket errors go to *errors.
  virtual std::vector<ReceivedFrame> receive(int64_t timeout_ns, std::vector<TransportError>* errors) = 0;
  // Sends frames in order; returns how many were sent; the rest is dropped, counted, and `error` says why.
  virtual std::size_t send_batch(std::size_t index, const std::vector<CanFrame>& frames, TransportError* error) = 0;
  virtual bool link_up(std::size_t index) const = 0;
  // Reopens what needs reopening (a re-created interface); returns the indices reopened.
  virtual std::vector<std::size_t> maintain() = 0;
  virtual const TxStats& tx_stats(std::size_t index) const = 0;
  virtual const TxQueueInfo& tx_queue(std::size_t index) const = 0;
  // Set-up warnings since the last call (a tx queue too short that could not be raised).
  virtual std::vector<TransportError> take_warnings() = 0;
};

}  // namespace hil::can
