#include "actuator_gw/socketcan_transport.hpp"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/sock_diag.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>

namespace hil::can {
namespace {

std::string errno_text(int e) { return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")"; }

struct can_frame to_kernel(const CanFrame& f) {
  struct can_frame k;
  std::memset(&k, 0, sizeof k);
  k.can_id = f.extended ? ((f.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (f.id & CAN_SFF_MASK);
  if (f.remote) k.can_id |= CAN_RTR_FLAG;
  if (f.error) k.can_id = (f.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  k.len = f.dlc > CAN_MAX_DLEN ? CAN_MAX_DLEN : f.dlc;
  std::memcpy(k.data, f.data.data(), k.len);
  return k;
}

CanFrame from_kernel(const struct can_frame& k) {
  CanFrame f;
  f.error = k.can_id & CAN_ERR_FLAG;
  f.extended = k.can_id & CAN_EFF_FLAG;
  f.remote = k.can_id & CAN_RTR_FLAG;
  f.id = f.error ? (k.can_id & CAN_ERR_MASK) : f.extended ? (k.can_id & CAN_EFF_MASK) : (k.can_id & CAN_SFF_MASK);
  f.dlc = k.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : k.len;
  std::memcpy(f.data.data(), k.data, f.dlc);
  return f;
}

struct ifreq make_ifreq(const std::string& name) {
  struct ifreq ifr;
  std::memset(&ifr, 0, sizeof ifr);
  std::strncpy(ifr.ifr_name, name.c_str(), IFNAMSIZ - 1);
  return ifr;
}

}  // namespace

int64_t SocketCanTransport::realtime_now_ns() {
  struct timespec ts;
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

SocketCanTransport::SocketCanTransport(std::vector<std::string> interfaces)
    : SocketCanTransport(std::move(interfaces), Options{}) {}

SocketCanTransport::SocketCanTransport(std::vector<std::string> interfaces, Options options) : options_(options) {
  if (interfaces.empty()) throw std::invalid_argument("SocketCanTransport: no CAN interface given");
  ctl_fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);  // -1 is handled: a socket per ioctl then
  for (auto& name : interfaces) {
    if (name.empty() || name.size() >= IFNAMSIZ)
      throw std::invalid_argument("SocketCanTransport: invalid interface name '" + name + "'");
    Interface iface;
    iface.name = name;
    interfaces_.push_back(std::move(iface));
  }
  try {
    for (auto& iface : interfaces_) open(iface);
  } catch (...) {
    for (auto& iface : interfaces_) close(iface);
    if (ctl_fd_ >= 0) ::close(ctl_fd_);
    throw;
  }
}

SocketCanTransport::~SocketCanTransport() {
  for (auto& iface : interfaces_) close(iface);
  if (ctl_fd_ >= 0) ::close(ctl_fd_);
}

bool SocketCanTransport::ifreq_ioctl(unsigned long request, void* ifr) const {
  if (ctl_fd_ >= 0) return ::ioctl(ctl_fd_, request, ifr) == 0;
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  const bool ok = ::ioctl(fd, request, ifr) == 0;
  const int e = errno;
  ::close(fd);
  errno = e;
  return ok;
}

int SocketCanTransport::ifindex_of(const std::string& name) const {
  struct ifreq ifr = make_ifreq(name);
  if (!ifreq_ioctl(SIOCGIFINDEX, &ifr)) return 0;
  return ifr.ifr_ifindex;
}

std::vector<TransportError> SocketCanTransport::take_warnings() {
  std::vector<TransportError> w;
  w.swap(warnings_);
  return w;
}

void SocketCanTransport::check_tx_queue(std::size_t index) {
  Interface& iface = interfaces_[index];
  struct ifreq ifr = make_ifreq(iface.name);
  iface.txq = TxQueueInfo{};
  if (!ifreq_ioctl(SIOCGIFTXQLEN, &ifr)) return;
  iface.txq.txqueuelen_at_open = iface.txq.txqueuelen = ifr.ifr_qlen;
  const int want = options_.min_txqueuelen;
  if (want <= 0 || ifr.ifr_qlen >= want) return;
  struct ifreq set = make_ifreq(iface.name);
  set.ifr_qlen = want;
  if (ifreq_ioctl(SIOCSIFTXQLEN, &set)) {
    iface.txq.txqueuelen = want;
    iface.txq.raised = true;
    return;
  }
  const int e = errno;
  iface.txq.too_short = true;
  warnings_.push_back({index, e,
                       "CAN interface " + iface.name + ": txqueuelen " + std::to_string(ifr.ifr_qlen) +
                           " is too short (a control period's burst x 2 needs " + std::to_string(want) +
                           ") and could not be raised: " + errno_text(e) +
                           "; frames beyond the queue are dropped (ENOBUFS). Fix: ip link set " + iface.name +
                           " txqueuelen " + std::to_string(want) + " (needs CAP_NET_ADMIN)"});
}

void SocketCanTransport::count_drop(Interface& iface, int e, std::size_t frames) {
  if (frames == 0) return;
  if (e == ENOBUFS) iface.tx.dropped_enobufs += frames;
  else if (e == EAGAIN || e == EWOULDBLOCK) iface.tx.dropped_eagain += frames;
  else iface.tx.dropped_other += frames;
  ++iface.tx.failed_calls;
  iface.tx.last_errno = e;
}

void SocketCanTransport::close(Interface& iface) {
  if (iface.fd >= 0) {
    if (options_.count_rx_drops) {  // keep what this socket counted across a reopen
      refresh_rx_drops();
      iface.dropped_before = iface.rx.dropped;
    }
    ::close(iface.fd);
  }
  iface.fd = -1;
}

void SocketCanTransport::refresh_rx_drops() {
  for (auto& iface : interfaces_) {
    if (iface.fd < 0) continue;
    uint32_t info[SK_MEMINFO_VARS] = {};
    socklen_t len = sizeof info;
    if (::getsockopt(iface.fd, SOL_SOCKET, SO_MEMINFO, info, &len) == 0 && len > SK_MEMINFO_DROPS * sizeof(uint32_t)) {
      const uint32_t now = iface.dropped_before + info[SK_MEMINFO_DROPS];
      if (now > iface.rx.dropped) iface.rx.dropped = now;
    }
  }
}

void SocketCanTransport::open(Interface& iface) {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) {
    const int e = errno;
    throw std::runtime_error("CAN interface " + iface.name + ": socket(AF_CAN, SOCK_RAW, CAN_RAW) failed: " +
                             errno_text(e) +
                             (e == EAFNOSUPPORT ? "; this kernel has no SocketCAN, run the command under deploy/vcan-run"
                                                : ""));
  }
  const int ifindex = ifindex_of(iface.name);
  if (ifindex == 0) {
    ::close(fd);
    throw std::runtime_error("CAN interface " + iface.name +
                             " does not exist; create it (ip link add dev " + iface.name +
                             " type vcan; ip link set up " + iface.name + ") or run under deploy/vcan-run");
  }
  if (options_.error_frames) {
    const can_err_mask_t mask =
        options_.error_mask != 0 ? (options_.error_mask & CAN_ERR_MASK)
                                 : (CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_TRX |
                                    CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED);
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
      const int e = errno;
      ::close(fd);
      throw std::runtime_error("CAN interface " + iface.name + ": CAN_RAW_ERR_FILTER: " + errno_text(e));
    }
  }
  if (!options_.accept.empty()) {
    std::vector<struct can_filter> filters;
    for (const auto& a : options_.accept)  // standard data frames only: EFF and RTR must be clear
      filters.push_back({a.id & CAN_SFF_MASK, (a.mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG});
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                     static_cast<socklen_t>(filters.size() * sizeof(struct can_filter))) != 0) {
      const int e = errno;
      ::close(fd);
      throw std::runtime_error("CAN interface " + iface.name + ": CAN_RAW_FILTER: " + errno_text(e));
    }
  }
  const int own = options_.receive_own_frames ? 1 : 0;
  ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &own, sizeof own);
  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0) {
    const int e = errno;
    ::close(fd);
    throw std::runtime_error("CAN interface " + iface.name + ": SO_TIMESTAMPNS: " + errno_text(e));
  }
  if (options_.rcvbuf_bytes > 0) {  // as candump -r: forced (as root), else as far as rmem_max allows
    const int want = options_.rcvbuf_bytes;
    if (::setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &want, sizeof want) != 0)
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &want, sizeof want);
  }
  if (options_.rcvbuf_bytes > 0 || options_.count_rx_drops) {
    int got = 0;
    socklen_t len = sizeof got;
    if (::getsockopt(fd, SOL_SOCKET, SO_RCVBUF, &got, &len) == 0) iface.rx.rcvbuf_bytes = got;
  }
  if (options_.count_rx_drops && ::setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) {
    const int e = errno;
    ::close(fd);
    throw std::runtime_error("CAN interface " + iface.name + ": SO_RXQ_OVFL: " + errno_text(e));
  }
  struct sockaddr_can addr;
  std::memset(&addr, 0, sizeof addr);
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifindex;
  if (::bind(fd, reinterpret_cast<struct sockaddr*>(&addr), sizeof addr) != 0) {
    const int e = errno;
    ::close(fd);
    throw std::runtime_error("CAN interface " + iface.name + ": bind failed: " + errno_text(e));
  }
  iface.fd = fd;
  iface.ifindex = ifindex;
  check_tx_queue(static_cast<std::size_t>(&iface - interfaces_.data()));
}

std::optional<std::size_t> SocketCanTransport::index_of(const std::string& name) const {
  for (std::size_t i = 0; i < interfaces_.size(); ++i)
    if (interfaces_[i].name == name) return i;
  return std::nullopt;
}

bool SocketCanTransport::send(std::size_t index, const CanFrame& frame, TransportError* error) {
  Interface& iface = interfaces_.at(index);
  if (iface.fd < 0) {
    count_drop(iface, ENODEV, 1);
    if (error) *error = {index, ENODEV, "CAN interface " + iface.name + " is not open (it vanished); frame dropped"};
    return false;
  }
  const struct can_frame k = to_kernel(frame);
  const ssize_t n = ::send(iface.fd, &k, sizeof k, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof k)) {
    ++iface.tx.sent;
    return true;
  }
  const int e = n < 0 ? errno : EIO;
  count_drop(iface, e, 1);
  if (error) *error = {index, e, "CAN interface " + iface.name + ": send failed: " + errno_text(e) + "; frame dropped"};
  return false;
}

std::vector<ReceivedFrame> SocketCanTransport::receive(int64_t timeout_ns, std::vector<TransportError>* errors) {
  std::vector<ReceivedFrame> frames;
  std::vector<struct pollfd> fds;
  std::vector<std::size_t> owners;
  for (std::size_t i = 0; i < interfaces_.size(); ++i) {
    if (interfaces_[i].fd < 0) continue;
    fds.push_back({interfaces_[i].fd, POLLIN, 0});
    owners.push_back(i);
  }
  constexpr std::size_t kWake = static_cast<std::size_t>(-1);
  for (const int fd : wake_fds_) {
    fds.push_back({fd, POLLIN, 0});
    owners.push_back(kWake);
  }
  if (fds.empty()) {
    if (timeout_ns > 0) {
      struct timespec ts{static_cast<time_t>(timeout_ns / 1000000000LL), static_cast<long>(timeout_ns % 1000000000LL)};
      ::nanosleep(&ts, nullptr);
    }
    return frames;
  }
  struct timespec ts{static_cast<time_t>(timeout_ns / 1000000000LL), static_cast<long>(timeout_ns % 1000000000LL)};
  const int ready = ::ppoll(fds.data(), fds.size(), &ts, nullptr);
  if (ready <= 0) return frames;
  for (std::size_t p = 0; p < fds.size(); ++p) {
    if (!(fds[p].revents & (POLLIN | POLLERR | POLLHUP))) continue;
    const std::size_t index = owners[p];
    if (index == kWake) {  // an eventfd: clear it; the caller takes what woke it
      uint64_t count = 0;
      [[maybe_unused]] const ssize_t n = ::read(fds[p].fd, &count, sizeof count);
      continue;
    }
    // recvmmsg: up to kBatch frames per system call (system calls are expensive in user-mode-linux).
    constexpr unsigned kBatch = 64;
    struct can_frame k[kBatch];
    struct iovec iov[kBatch];
    alignas(struct cmsghdr) char control[kBatch][CMSG_SPACE(sizeof(struct timespec)) + CMSG_SPACE(sizeof(uint32_t))];
    struct mmsghdr msgs[kBatch];
    for (;;) {
      std::memset(msgs, 0, sizeof msgs);
      for (unsigned i = 0; i < kBatch; ++i) {
        iov[i] = {&k[i], sizeof k[i]};
        msgs[i].msg_hdr.msg_iov = &iov[i];
        msgs[i].msg_hdr.msg_iovlen = 1;
        msgs[i].msg_hdr.msg_control = control[i];
        msgs[i].msg_hdr.msg_controllen = sizeof control[i];
      }
      const int n = ::recvmmsg(fds[p].fd, msgs, kBatch, MSG_DONTWAIT, nullptr);
      if (n < 0) {
        const int e = errno;
        if (e == EAGAIN || e == EWOULDBLOCK || e == EINTR) break;
        if (errors)
          errors->push_back({index, e, "CAN interface " + interfaces_[index].name + ": receive: " + errno_text(e)});
        if (e == ENODEV) close(interfaces_[index]);
        break;
      }
      for (int m = 0; m < n; ++m) {
        if (msgs[m].msg_len < CAN_MTU) continue;  // not a classic frame
        ReceivedFrame r;
        r.interface_index = index;
        r.frame = from_kernel(k[m]);
        for (struct cmsghdr* c = CMSG_FIRSTHDR(&msgs[m].msg_hdr); c; c = CMSG_NXTHDR(&msgs[m].msg_hdr, c)) {
          if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
            struct timespec t;
            std::memcpy(&t, CMSG_DATA(c), sizeof t);
            r.rx_stamp_ns = static_cast<int64_t>(t.tv_sec) * 1000000000LL + t.tv_nsec;
          } else if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
            uint32_t dropped = 0;  // the socket's drops so far (attached once there are any)
            std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
            auto& rx = interfaces_[index].rx;
            if (interfaces_[index].dropped_before + dropped > rx.dropped)
              rx.dropped = interfaces_[index].dropped_before + dropped;
          }
        }
        ++interfaces_[index].rx.received;
        frames.push_back(r);
      }
      if (static_cast<unsigned>(n) < kBatch) break;
    }
  }
  return frames;
}

std::size_t SocketCanTransport::send_batch(std::size_t index, const std::vector<CanFrame>& frames,
                                           TransportError* error) {
  Interface& iface = interfaces_.at(index);
  if (frames.empty()) return 0;
  if (iface.fd < 0) {
    count_drop(iface, ENODEV, frames.size());
    if (error) *error = {index, ENODEV, "CAN interface " + iface.name + " is not open (it vanished); frames dropped"};
    return 0;
  }
  std::vector<struct can_frame> k(frames.size());
  std::vector<struct iovec> iov(frames.size());
  std::vector<struct mmsghdr> msgs(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    k[i] = to_kernel(frames[i]);
    iov[i] = {&k[i], sizeof k[i]};
    std::memset(&msgs[i], 0, sizeof msgs[i]);
    msgs[i].msg_hdr.msg_iov = &iov[i];
    msgs[i].msg_hdr.msg_iovlen = 1;
  }
  const std::size_t total = frames.size();
  int n = ::sendmmsg(iface.fd, msgs.data(), static_cast<unsigned>(total), MSG_DONTWAIT);
  std::size_t sent = n < 0 ? 0 : static_cast<std::size_t>(n);
  int e = n < 0 ? errno : 0;
  if (n >= 0 && sent < total) {
    // sendmmsg() stopped early without an errno (the error of the message that failed is lost): offer the
    // rest once more now; that either sends it or says why not.
    const int m = ::sendmmsg(iface.fd, msgs.data() + sent, static_cast<unsigned>(total - sent), MSG_DONTWAIT);
    if (m < 0) e = errno;
    else {
      sent += static_cast<std::size_t>(m);
      if (sent < total) e = ENOBUFS;  // stopped early twice: taken to be the full tx queue
    }
  }
  iface.tx.sent += sent;
  if (sent == total) return total;
  count_drop(iface, e, total - sent);
  if (error)
    *error = {index, e, "CAN interface " + iface.name + ": sent " + std::to_string(sent) + " of " +
                            std::to_string(total) + " frames: " + errno_text(e) + "; the rest dropped"};
  return sent;
}

bool SocketCanTransport::link_up(std::size_t index) const {
  struct ifreq ifr = make_ifreq(interfaces_.at(index).name);
  return ifreq_ioctl(SIOCGIFFLAGS, &ifr) && (ifr.ifr_flags & IFF_UP);
}

std::vector<std::size_t> SocketCanTransport::maintain() {
  std::vector<std::size_t> reopened;
  for (std::size_t i = 0; i < interfaces_.size(); ++i) {
    Interface& iface = interfaces_[i];
    const int now_index = ifindex_of(iface.name);
    if (iface.fd >= 0 && now_index == iface.ifindex) continue;
    if (now_index == 0) {
      close(iface);
      continue;
    }
    close(iface);
    try {
      open(iface);
      reopened.push_back(i);
    } catch (const std::exception&) {
      // stays closed; tried again on the next call
    }
  }
  return reopened;
}

}  // namespace hil::can
