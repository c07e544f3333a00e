#include "selftouch/fri/udp.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>

#include "selftouch/host/error.hpp"

namespace selftouch::fri {

std::uint16_t UdpEndpoint::port() const { return ntohs(addr.sin_port); }
std::uint32_t UdpEndpoint::ipv4() const { return ntohl(addr.sin_addr.s_addr); }

std::string UdpEndpoint::toString() const {
  if (!valid()) return "<none>";
  char buf[INET_ADDRSTRLEN] = {};
  inet_ntop(AF_INET, &addr.sin_addr, buf, sizeof(buf));
  return std::string(buf) + ":" + std::to_string(port());
}

UdpEndpoint UdpEndpoint::parse(const std::string& address, std::uint16_t port) {
  UdpEndpoint e;
  e.addr.sin_family = AF_INET;
  e.addr.sin_port = htons(port);
  if (inet_pton(AF_INET, address.c_str(), &e.addr.sin_addr) != 1) {
    throw host::Error("not a numeric IPv4 address: '" + address + "'");
  }
  return e;
}

UdpSocket::UdpSocket(const std::string& bind_address, std::uint16_t port) {
  const UdpEndpoint local = UdpEndpoint::parse(bind_address, port);
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw host::SystemError("socket(AF_INET, SOCK_DGRAM)", errno);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local.addr), sizeof(local.addr)) != 0) {
    const int err = errno;
    ::close(fd_);
    throw host::SystemError("bind UDP " + local.toString(), err);
  }
  sockaddr_in bound{};
  socklen_t len = sizeof(bound);
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &len);
  local_port_ = ntohs(bound.sin_port);
  const int on = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof(on));  // best effort: kernel arrival times
  // Never block in sendto/recvfrom: waiting is done with poll only.
  ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) | O_NONBLOCK);
}

UdpSocket::~UdpSocket() {
  if (fd_ >= 0) ::close(fd_);
}

long UdpSocket::receive(std::span<std::uint8_t> buf, UdpEndpoint& from, std::int64_t timeout_ns,
                        std::int64_t* arrival_ns) {
  for (;;) {
    iovec iov{buf.data(), buf.size()};
    alignas(cmsghdr) std::array<char, CMSG_SPACE(sizeof(timespec))> control{};
    msghdr msg{};
    msg.msg_name = &from.addr;
    msg.msg_namelen = sizeof(from.addr);
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.data();
    msg.msg_controllen = control.size();
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_TRUNC);
    if (n >= 0) {
      if (arrival_ns != nullptr) {
        const std::int64_t mono = monotonicNs();
        *arrival_ns = mono;
        for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(&msg, c)) {
          if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_TIMESTAMPNS) {
            timespec ts{};
            std::memcpy(&ts, CMSG_DATA(c), sizeof(ts));
            timespec now_rt{};
            clock_gettime(CLOCK_REALTIME, &now_rt);
            const std::int64_t age = (static_cast<std::int64_t>(now_rt.tv_sec) - ts.tv_sec) * 1000000000 +
                                     (now_rt.tv_nsec - ts.tv_nsec);
            if (age >= 0 && age < 10'000'000'000) *arrival_ns = mono - age;
          }
        }
      }
      return static_cast<long>(n);
    }
    if (errno == EINTR) continue;
    if (errno == ECONNREFUSED) continue;  // ICMP from an earlier send; not a receive error
    if (errno != EAGAIN && errno != EWOULDBLOCK) return -1;
    if (timeout_ns <= 0) return 0;
    pollfd p{fd_, POLLIN, 0};
    timespec ts{static_cast<time_t>(timeout_ns / 1000000000), static_cast<long>(timeout_ns % 1000000000)};
    const std::int64_t start = monotonicNs();
    const int r = ::ppoll(&p, 1, &ts, nullptr);
    if (r < 0 && errno != EINTR) return -1;
    timeout_ns -= monotonicNs() - start;
    if (r == 0 && timeout_ns <= 0) return 0;
  }
}

bool UdpSocket::send(std::span<const std::uint8_t> data, const UdpEndpoint& to) {
  for (;;) {
    const ssize_t n = ::sendto(fd_, data.data(), data.size(), 0, reinterpret_cast<const sockaddr*>(&to.addr),
                               sizeof(to.addr));
    if (n == static_cast<ssize_t>(data.size())) return true;
    if (n < 0 && errno == EINTR) continue;
    return false;
  }
}

std::int64_t monotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

void sleepUntilNs(std::int64_t deadline_ns) {
  timespec ts{static_cast<time_t>(deadline_ns / 1000000000), static_cast<long>(deadline_ns % 1000000000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

bool setRealtimePriority(int priority) {
  if (priority <= 0) return false;
  sched_param sp{};
  sp.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
}

}  // namespace selftouch::fri
