#include "selftouch/transport/can_socket.hpp"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "selftouch/host/error.hpp"
#include "selftouch/transport/transport.hpp"

namespace selftouch::host {
namespace {

std::string sysMessage(int err) { return std::strerror(err); }

std::int64_t realtimeNowUs() {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000 + ts.tv_nsec / 1000;
}

}  // namespace

CanFilter CanFilter::standardDataFrame(std::uint32_t id11) {
  return CanFilter{id11 & CAN_SFF_MASK, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
}

CanSocket::CanSocket(const std::string& iface, const CanSocketOptions& options) : iface_(iface) {
  const std::string where = "CAN interface '" + iface + "'";
  if (iface.empty() || iface.size() >= IFNAMSIZ) throw DeviceError(where + ": invalid interface name");
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (fd_ < 0) {
    const int err = errno;
    if (err == EAFNOSUPPORT) {
      throw DeviceError(where + ": this kernel has no SocketCAN (socket(PF_CAN) failed: " + sysMessage(err) +
                        "; load the can and can-raw modules)");
    }
    throw DeviceError(where + ": socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: " + sysMessage(err));
  }
  // Callers pass errno captured before building the message (allocation may clobber it).
  auto fail = [&](const std::string& what, int err) {
    ::close(fd_);
    fd_ = -1;
    throw DeviceError(where + ": " + what + ": " + sysMessage(err));
  };

  auto failErrno = [&](const char* what) {
    const int err = errno;
    fail(what, err);
  };

  const unsigned index = ::if_nametoindex(iface.c_str());
  if (index == 0) {
    const int err = errno;
    fail("no such network interface (ip link add dev " + iface + " type vcan, or plug the adapter)", err);
  }

  if (options.fd_frames) {
    const int on = 1;
    // Only interfaces with the CAN FD MTU (72) accept FD frames; the option itself always works.
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) == 0) {
      ifreq ifr{};
      std::strncpy(ifr.ifr_name, iface.c_str(), IFNAMSIZ - 1);
      if (::ioctl(fd_, SIOCGIFMTU, &ifr) == 0) fd_capable_ = ifr.ifr_mtu == static_cast<int>(CANFD_MTU);
    }
  }
  {
    std::vector<can_filter> filters;
    filters.reserve(options.filters.size());
    for (const auto& f : options.filters) filters.push_back(can_filter{f.id, f.mask});
    // No filters given: the kernel default (one filter passing everything) stays.
    if (!filters.empty() && ::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                                         static_cast<socklen_t>(filters.size() * sizeof(can_filter))) != 0) {
      failErrno("setting the receive filters failed");
    }
  }
  if (options.error_frames) {
    const can_err_mask_t mask = CAN_ERR_MASK;
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
      failErrno("enabling error frames failed");
    }
  }
  if (options.receive_own) {
    const int on = 1;
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, &on, sizeof on) != 0) {
      failErrno("CAN_RAW_RECV_OWN_MSGS failed");
    }
  }
  {
    const int on = 1;
    if (::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMP, &on, sizeof on) != 0) failErrno("SO_TIMESTAMP failed");
    if (::setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0) failErrno("SO_RXQ_OVFL failed");
  }
  if (options.receive_buffer_bytes > 0) {
    // A bigger queue rides out scheduling hiccups at 1.9 kHz; FORCE needs CAP_NET_ADMIN, so fall back.
    const int bytes = options.receive_buffer_bytes;
    if (::setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &bytes, sizeof bytes) != 0) {
      (void)::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &bytes, sizeof bytes);
    }
  }

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) failErrno("bind failed");

  wake_fd_ = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (wake_fd_ < 0) failErrno("eventfd failed");
}

CanSocket::~CanSocket() {
  if (fd_ >= 0) ::close(fd_);
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

void CanSocket::wake() {
  const std::uint64_t one = 1;
  (void)!::write(wake_fd_, &one, sizeof one);
}

CanSocket::Wait CanSocket::receive(CanReception& out, std::chrono::milliseconds timeout) {
  while (true) {
    canfd_frame raw{};
    iovec iov{&raw, sizeof raw};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(timeval)) + CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      if (err != EAGAIN && err != EWOULDBLOCK) {
        last_errno_ = err;
        return Wait::kError;
      }
      if (timeout.count() <= 0) return Wait::kTimeout;
      pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
      const int r = ::poll(fds, 2, static_cast<int>(timeout.count()));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) {
        last_errno_ = errno;
        return Wait::kError;
      }
      if (r == 0) return Wait::kTimeout;
      if ((fds[1].revents & POLLIN) != 0) {
        std::uint64_t v = 0;
        (void)!::read(wake_fd_, &v, sizeof v);
        return Wait::kWoken;
      }
      if ((fds[0].revents & (POLLERR | POLLHUP | POLLNVAL)) != 0 && (fds[0].revents & POLLIN) == 0) {
        last_errno_ = ENETDOWN;
        return Wait::kError;
      }
      timeout = std::chrono::milliseconds(0);  // data is there now; one more non-blocking read
      continue;
    }
    const std::int64_t mono_now = monotonicNowNs();
    std::int64_t wall_us = 0;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMP) {
        timeval tv{};
        std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
        wall_us = static_cast<std::int64_t>(tv.tv_sec) * 1'000'000 + tv.tv_usec;
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::memcpy(&kernel_drops_, CMSG_DATA(c), sizeof kernel_drops_);
      }
    }
    const std::int64_t wall_now = realtimeNowUs();
    if (wall_us == 0) wall_us = wall_now;
    out.wall_time_us = wall_us;
    out.host_time_ns = mono_now - (wall_now - wall_us) * 1000;

    SocketCanFrame& f = out.frame;
    f = SocketCanFrame{};
    const canid_t id = raw.can_id;
    f.error = (id & CAN_ERR_FLAG) != 0;
    f.extended = !f.error && (id & CAN_EFF_FLAG) != 0;
    f.remote = !f.error && (id & CAN_RTR_FLAG) != 0;
    f.id = f.error ? (id & CAN_ERR_MASK) : f.extended ? (id & CAN_EFF_MASK) : (id & CAN_SFF_MASK);
    if (n == static_cast<ssize_t>(CANFD_MTU)) {
      f.fd = true;
      f.fd_flags = raw.flags;
      f.len = raw.len > CANFD_MAX_DLEN ? CANFD_MAX_DLEN : raw.len;
    } else if (n == static_cast<ssize_t>(CAN_MTU)) {
      const auto* classic = reinterpret_cast<const can_frame*>(&raw);
      f.len = classic->len > CAN_MAX_DLEN ? CAN_MAX_DLEN : classic->len;
      if (classic->len == CAN_MAX_DLEN && classic->len8_dlc > CAN_MAX_DLEN) f.len8_dlc = classic->len8_dlc;
    } else {
      continue;  // not a CAN frame size (CAN XL on newer kernels): not ours, read the next one
    }
    if (!f.remote) std::memcpy(f.data.data(), raw.data, f.len);  // a remote frame's len is its DLC
    return Wait::kFrame;
  }
}

Status CanSocket::send(const SocketCanFrame& frame) {
  canfd_frame raw{};
  canid_t id = 0;
  if (frame.error) {
    id = (frame.id & CAN_ERR_MASK) | CAN_ERR_FLAG;
  } else if (frame.extended) {
    id = (frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG;
  } else {
    id = frame.id & CAN_SFF_MASK;
  }
  if (frame.remote) id |= CAN_RTR_FLAG;
  raw.can_id = id;
  std::size_t size = CAN_MTU;
  if (frame.fd) {
    if (!fd_capable_ || frame.len > CANFD_MAX_DLEN) return StatusCode::kInvalidArgument;
    raw.len = frame.len;
    raw.flags = frame.fd_flags;
    size = CANFD_MTU;
  } else {
    if (frame.len > CAN_MAX_DLEN) return StatusCode::kInvalidArgument;
    auto* classic = reinterpret_cast<can_frame*>(&raw);
    classic->len = frame.len;
    if (frame.len == CAN_MAX_DLEN && frame.len8_dlc > CAN_MAX_DLEN) classic->len8_dlc = frame.len8_dlc;
  }
  std::memcpy(raw.data, frame.data.data(), frame.len);
  const ssize_t n = ::send(fd_, &raw, size, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(size)) return Status::ok();
  last_errno_ = n < 0 ? errno : EIO;
  if (last_errno_ == ENOBUFS || last_errno_ == EAGAIN) return StatusCode::kResourceExhausted;
  if (last_errno_ == EINVAL) return StatusCode::kInvalidArgument;
  return StatusCode::kUnavailable;
}

}  // namespace selftouch::host
