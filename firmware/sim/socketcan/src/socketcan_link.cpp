#include "selftouch/fwsim/socketcan_link.hpp"

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace selftouch::fwsim {

SocketCanLink::SocketCanLink(const std::string& iface, std::uint32_t command_id, bool all_frames) {
  const std::string where = "CAN interface '" + iface + "': ";
  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (fd_ < 0) {
    const int err = errno;
    throw std::runtime_error(
        where + "socket(PF_CAN) failed: " + std::strerror(err) +
        (err == EAFNOSUPPORT ? " (this kernel has no SocketCAN; modprobe can-raw)" : ""));
  }
  auto fail = [&](const char* what) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error(where + what + ": " + std::strerror(err));
  };
  const unsigned index = ::if_nametoindex(iface.c_str());
  if (index == 0) fail("no such interface");
  if (!all_frames) {
    const can_filter filter{command_id & CAN_SFF_MASK, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
    if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter) != 0) fail("CAN_RAW_FILTER");
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) fail("bind");
}

SocketCanLink::~SocketCanLink() {
  if (fd_ >= 0) ::close(fd_);
}

Status SocketCanLink::send(const hal::CanFrame& frame) {
  if (frame.dlc > CAN_MAX_DLEN) {
    ++counters_.send_failed;
    return StatusCode::kInvalidArgument;
  }
  can_frame raw{};
  raw.can_id = frame.extended ? ((frame.id & CAN_EFF_MASK) | CAN_EFF_FLAG) : (frame.id & CAN_SFF_MASK);
  if (frame.remote) raw.can_id |= CAN_RTR_FLAG;
  raw.len = frame.dlc;
  std::memcpy(raw.data, frame.data.data(), frame.dlc);
  const ssize_t n = ::send(fd_, &raw, sizeof raw, MSG_DONTWAIT);
  if (n == static_cast<ssize_t>(sizeof raw)) {
    ++counters_.sent;
    return Status::ok();
  }
  if (n < 0 && (errno == ENOBUFS || errno == EAGAIN)) {
    ++counters_.send_busy;
    return StatusCode::kResourceExhausted;
  }
  ++counters_.send_failed;
  return StatusCode::kUnavailable;
}

bool SocketCanLink::receive(hal::CanFrame& out) {
  while (true) {
    can_frame raw{};
    const ssize_t n = ::recv(fd_, &raw, sizeof raw, MSG_DONTWAIT);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) ++counters_.receive_errors;
      return false;
    }
    if (n != static_cast<ssize_t>(sizeof raw)) continue;  // not a classic frame
    if ((raw.can_id & CAN_ERR_FLAG) != 0) continue;
    out = hal::CanFrame{};
    out.extended = (raw.can_id & CAN_EFF_FLAG) != 0;
    out.remote = (raw.can_id & CAN_RTR_FLAG) != 0;
    out.id = out.extended ? (raw.can_id & CAN_EFF_MASK) : (raw.can_id & CAN_SFF_MASK);
    out.dlc = raw.len > CAN_MAX_DLEN ? CAN_MAX_DLEN : raw.len;
    std::memcpy(out.data.data(), raw.data, out.dlc);
    ++counters_.received;
    return true;
  }
}

}  // namespace selftouch::fwsim
