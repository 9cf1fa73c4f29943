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
// Sending never blocks (non-blocking sockets, MSG_DONTWAIT): a frame the kernel does not take now is dropped
// and counted per interface (tx_stats(): ENOBUFS = the interface's tx queue is full, EAGAIN = the socket's
// send buffer is full, other errors such as ENETDOWN). A period's burst must fit the tx queue, so at open the
// transport reads txqueuelen (SIOCGIFTXQLEN) and, when it is below Options::min_txqueuelen, raises it
// (SIOCSIFTXQLEN, needs CAP_NET_ADMIN); if that fails, take_warnings() says so with the command that fixes it.
// Options::accept sets acceptance filters (CAN_RAW_FILTER), as a CAN controller's: the kernel drops every other
// standard data frame before it reaches the socket (extended and remote frames then never pass).
// Interface state: link_up() reads IFF_UP with SIOCGIFFLAGS. When an interface goes away or down, a send
// fails (ENETDOWN, ENODEV) and receive() reports the error once; maintain() reopens a socket whose interface
// was deleted and re-created. Nothing is queued inside the transport: a frame that cannot be sent now is
// dropped and reported, so that a stale frame can never be sent later.
//
// The CanBus port of the loops (actuator_gw/can_bus.hpp, which also defines ReceivedFrame, TransportError,
// TxStats and TxQueueInfo). Not thread-safe:
// one thread owns a transport. Not copyable.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "actuator_gw/can_bus.hpp"

namespace hil::can {

class SocketCanTransport final : public CanBus {
 public:
  struct Options {
    bool error_frames = true;
    bool receive_own_frames = false;
    // At open, an interface whose txqueuelen is below this is raised to it (0: leave it alone).
    int min_txqueuelen = 0;
    // Acceptance filters (CAN_RAW_FILTER; empty: every frame): a standard data frame that passes none of them
    // never reaches the socket, so it neither wakes the loop nor costs a receive. Foreign traffic at the bus's
    // full rate otherwise wakes every process on the bus for every few frames (in the user-mode guest each
    // wake costs a few system calls of ~0.1 ms). Error frames are not filtered (error_frames decides).
    std::vector<CanIdFilter> accept;
    // Error classes received when error_frames is set (CAN_RAW_ERR_FILTER); 0: the classes listed above. The
    // bus logger (actuator_gw/can_log.cpp) asks for every class (CAN_ERR_MASK), as candump's #FFFFFFFF.
    uint32_t error_mask = 0;
    // The socket's receive buffer in bytes (0: the kernel's default): SO_RCVBUFFORCE (needs CAP_NET_ADMIN),
    // else SO_RCVBUF (capped by net.core.rmem_max), as candump -r. What the kernel granted: rx_stats().
    int rcvbuf_bytes = 0;
    // Count the frames the kernel dropped because the receive buffer was full (SO_RXQ_OVFL): rx_stats().
    bool count_rx_drops = false;
  };
  // Receive side of one interface (with Options::count_rx_drops / rcvbuf_bytes).
  struct RxStats {
    uint64_t received = 0;       // frames receive() returned
    uint32_t dropped = 0;        // frames the kernel dropped for a full receive buffer (SO_RXQ_OVFL)
    int rcvbuf_bytes = -1;       // SO_RCVBUF as read back after open (the kernel doubles what was asked)
  };

  // Opens one socket per interface name. Throws std::runtime_error naming the interface and saying what to
  // do when AF_CAN is missing (no SocketCAN in this kernel: run under deploy/vcan-run) or the interface does
  // not exist.
  explicit SocketCanTransport(std::vector<std::string> interfaces);
  SocketCanTransport(std::vector<std::string> interfaces, Options options);
  ~SocketCanTransport();
  SocketCanTransport(const SocketCanTransport&) = delete;
  SocketCanTransport& operator=(const SocketCanTransport&) = delete;

  std::size_t size() const override { return interfaces_.size(); }
  const std::string& interface_name(std::size_t index) const override { return interfaces_.at(index).name; }
  std::optional<std::size_t> index_of(const std::string& name) const;

  // Sends one frame now; false (and an error in `error`) when the kernel refuses it (interface down, tx queue
  // full). The frame is then dropped, never retried.
  bool send(std::size_t interface_index, const CanFrame& frame, TransportError* error = nullptr);

  // Sends frames in order with one system call (sendmmsg, MSG_DONTWAIT); returns how many were sent. When
  // the kernel takes only part of them, the rest is offered once more at once (the same call learns why it
  // stopped); what it still refuses is dropped (never kept for later), counted in tx_stats() and `error`
  // says why.
  std::size_t send_batch(std::size_t interface_index, const std::vector<CanFrame>& frames,
                         TransportError* error = nullptr) override;

  // Waits up to timeout_ns (0: do not wait) for frames on any interface and returns all that are ready.
  // Socket errors (for example ENETDOWN after the interface went down) go to *errors.
  std::vector<ReceivedFrame> receive(int64_t timeout_ns, std::vector<TransportError>* errors = nullptr) override;
  // An extra descriptor receive() waits on beside the sockets (an eventfd such as
  // hil::dds::Reader::data_available_fd()): when it is readable, receive() reads it (clearing it) and returns,
  // so that a loop wakes for a DDS sample without polling. Not owned.
  void add_wake_fd(int fd) { wake_fds_.push_back(fd); }

  // IFF_UP of the interface (false when it does not exist).
  bool link_up(std::size_t interface_index) const override;
  // Reopens sockets whose interface was deleted and re-created (new ifindex); returns the indices reopened.
  std::vector<std::size_t> maintain() override;

  const TxStats& tx_stats(std::size_t interface_index) const override { return interfaces_.at(interface_index).tx; }
  // Receive counters; `dropped` is the latest SO_RXQ_OVFL count the kernel attached to a frame, or the
  // socket's drop counter (SO_MEMINFO) when refresh_rx_drops() read it later (drops after the last frame).
  const RxStats& rx_stats(std::size_t interface_index) const { return interfaces_.at(interface_index).rx; }
  void refresh_rx_drops();
  const TxQueueInfo& tx_queue(std::size_t interface_index) const override {
    return interfaces_.at(interface_index).txq;
  }
  // Warnings about the interfaces' set-up since the last call (a tx queue too short that could not be
  // raised, with the command that fixes it); made at open and when maintain() reopens a socket.
  std::vector<TransportError> take_warnings() override;

  // CLOCK_REALTIME now in ns, the clock of rx_stamp_ns.
  static int64_t realtime_now_ns();

 private:
  std::vector<int> wake_fds_;
  struct Interface {
    std::string name;
    int fd = -1;
    int ifindex = 0;
    TxStats tx;
    TxQueueInfo txq;
    RxStats rx;
    uint32_t dropped_before = 0;  // drops counted by sockets of this interface closed by maintain()
  };
  void open(Interface& iface);
  void close(Interface& iface);
  void check_tx_queue(std::size_t index);
  void count_drop(Interface& iface, int errno_value, std::size_t frames);
  bool ifreq_ioctl(unsigned long request, void* ifr) const;  // on the control socket
  int ifindex_of(const std::string& name) const;             // 0 when the interface does not exist

  std::vector<Interface> interfaces_;
  Options options_;
  int ctl_fd_ = -1;  // AF_INET datagram socket kept open for the interface ioctls (a socket per call costs 3 system calls)
  std::vector<TransportError> warnings_;
};

}  // namespace hil::can
