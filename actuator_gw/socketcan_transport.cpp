#include "actuator_gw/socketcan_transport.hpp"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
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

int interface_index(const std::string& name) {
  return static_cast<int>(::if_nametoindex(name.c_str()));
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
  for (auto& name : interfaces) {
    if (name.empty() || name.size() >= IFNAMSIZ)
      throw std::invalid_argument("SocketCanTransport: invalid interface name '" + name + "'");
    interfaces_.push_back(Interface{name, -1, 0});
  }
  try {
    for (auto& iface : interfaces_) open(iface);
  } catch (...) {
    for (auto& iface : interfaces_) close(iface);
    throw;
  }
}

SocketCanTransport::~SocketCanTransport() {
  for (auto& iface : interfaces_) close(iface);
}

void SocketCanTransport::close(Interface& iface) {
  if (iface.fd >= 0) ::close(iface.fd);
  iface.fd = -1;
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
  const int ifindex = interface_index(iface.name);
  if (ifindex == 0) {
    ::close(fd);
    throw std::runtime_error("CAN interface " + iface.name +
                             " does not exist; create it (ip link add dev " + iface.name +
                             " type vcan; ip link set up " + iface.name + ") or run under deploy/vcan-run");
  }
  if (options_.error_frames) {
    const can_err_mask_t mask = CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_TRX |
                                CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR | CAN_ERR_RESTARTED;
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
      const int e = errno;
      ::close(fd);
      throw std::runtime_error("CAN interface " + iface.name + ": CAN_RAW_ERR_FILTER: " + errno_text(e));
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
}

std::optional<std::size_t> SocketCanTransport::index_of(const std::string& name) const {
  for (std::size_t i = 0; i < interfaces_.size(); ++i)
    if (interfaces_[i].name == name) return i;
  return std::nullopt;
}

bool SocketCanTransport::send(std::size_t index, const CanFrame& frame, TransportError* error) {
  Interface& iface = interfaces_.at(index);
  if (iface.fd < 0) {
    if (error) *error = {index, ENODEV, "CAN interface " + iface.name + " is not open (it vanished); frame dropped"};
    return false;
  }
  const struct can_frame k = to_kernel(frame);
  const ssize_t n = ::write(iface.fd, &k, sizeof k);
  if (n == static_cast<ssize_t>(sizeof k)) return true;
  const int e = n < 0 ? errno : EIO;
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
    // recvmmsg: up to kBatch frames per system call (system calls are expensive in user-mode-linux).
    constexpr unsigned kBatch = 64;
    struct can_frame k[kBatch];
    struct iovec iov[kBatch];
    alignas(struct cmsghdr) char control[kBatch][CMSG_SPACE(sizeof(struct timespec))];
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
          }
        }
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
  const int n = ::sendmmsg(iface.fd, msgs.data(), static_cast<unsigned>(msgs.size()), 0);
  if (n == static_cast<int>(frames.size())) return frames.size();
  const int e = n < 0 ? errno : ENOBUFS;
  if (error)
    *error = {index, e, "CAN interface " + iface.name + ": sent " + std::to_string(n < 0 ? 0 : n) + " of " +
                            std::to_string(frames.size()) + " frames: " + errno_text(e) + "; the rest dropped"};
  return n < 0 ? 0 : static_cast<std::size_t>(n);
}

bool SocketCanTransport::link_up(std::size_t index) const {
  const Interface& iface = interfaces_.at(index);
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  struct ifreq ifr;
  std::memset(&ifr, 0, sizeof ifr);
  std::strncpy(ifr.ifr_name, iface.name.c_str(), IFNAMSIZ - 1);
  const bool ok = ::ioctl(fd, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP);
  ::close(fd);
  return ok;
}

std::vector<std::size_t> SocketCanTransport::maintain() {
  std::vector<std::size_t> reopened;
  for (std::size_t i = 0; i < interfaces_.size(); ++i) {
    Interface& iface = interfaces_[i];
    const int now_index = interface_index(iface.name);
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
