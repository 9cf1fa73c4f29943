#pragma once
// SocketCAN transport: raw CAN sockets on several interfaces, with error frames and receive timestamps.
//
// Only the kernel's API is used (AF_CAN, SOCK_RAW, CAN_RAW; linux/can.h, linux/can/raw.h, linux/can/error.h):
//   - one raw socket per interface, bound to it, non-blocking;
//   - CAN_RAW_ERR_FILTER enables controller error frames: bus-off, controller restarted, controller problems
//     (error warning / passive, overflows), tx timeout, protocol violations, transceiver, no ACK, lost
//     arbitration; they arrive as frames with CanFrame::error set (classify with classify_error_frame());
//   - SO_TIMESTAMPNS gives every received frame the kernel's receive time (CLOCK_REALTIME, ns);
//   - own frames are not looped back to this socket (the kernel's default; other sockets on the same
//     interface, such as candump or cylinder_sim, do see them).
// Interface state: link_up() reads IFF_UP with SIOCGIFFLAGS. When an interface goes away or down, a send
// fails (ENETDOWN, ENODEV) and receive() reports the error once; maintain() reopens a socket whose interface
// was deleted and re-created. Nothing is queued inside the transport: a frame that cannot be sent now is
// dropped and reported, so that a stale frame can never be sent later.
//
// Not thread-safe: one thread owns a transport. Not copyable.
#include <cstdint>
#include <optional>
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

class SocketCanTransport final {
 public:
  struct Options {
    bool error_frames = true;
    bool receive_own_frames = false;
  };

  // Opens one socket per interface name. Throws std::runtime_error naming the interface and saying what to
  // do when AF_CAN is missing (no SocketCAN in this kernel: run under deploy/vcan-run) or the interface does
  // not exist.
  explicit SocketCanTransport(std::vector<std::string> interfaces);
  SocketCanTransport(std::vector<std::string> interfaces, Options options);
  ~SocketCanTransport();
  SocketCanTransport(const SocketCanTransport&) = delete;
  SocketCanTransport& operator=(const SocketCanTransport&) = delete;

  std::size_t size() const { return interfaces_.size(); }
  const std::string& interface_name(std::size_t index) const { return interfaces_.at(index).name; }
  std::optional<std::size_t> index_of(const std::string& name) const;

  // Sends one frame now; false (and an error in `error`) when the kernel refuses it (interface down, tx queue
  // full). The frame is then dropped, never retried.
  bool send(std::size_t interface_index, const CanFrame& frame, TransportError* error = nullptr);

  // Sends frames in order with one system call (sendmmsg); returns how many were sent. On a failure the
  // rest is dropped (never retried) and `error` says why.
  std::size_t send_batch(std::size_t interface_index, const std::vector<CanFrame>& frames,
                         TransportError* error = nullptr);

  // Waits up to timeout_ns (0: do not wait) for frames on any interface and returns all that are ready.
  // Socket errors (for example ENETDOWN after the interface went down) go to *errors.
  std::vector<ReceivedFrame> receive(int64_t timeout_ns, std::vector<TransportError>* errors = nullptr);

  // IFF_UP of the interface (false when it does not exist).
  bool link_up(std::size_t interface_index) const;
  // Reopens sockets whose interface was deleted and re-created (new ifindex); returns the indices reopened.
  std::vector<std::size_t> maintain();

  // CLOCK_REALTIME now in ns, the clock of rx_stamp_ns.
  static int64_t realtime_now_ns();

 private:
  struct Interface {
    std::string name;
    int fd = -1;
    int ifindex = 0;
  };
  void open(Interface& iface);
  void close(Interface& iface);

  std::vector<Interface> interfaces_;
  Options options_;
};

}  // namespace hil::can
