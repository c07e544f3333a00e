// Minimal IPv4 UDP socket used by the FRI endpoint and the FRI simulator (RAII, non-copyable).
// Set-up functions throw host::SystemError / host::DeviceError; the per-packet functions never throw
// or allocate and are real-time safe.
#pragma once

#include <netinet/in.h>

#include <cstdint>
#include <span>
#include <string>

namespace selftouch::fri {

/// An IPv4 address + port (network order inside, host order in the accessors).
struct UdpEndpoint {
  sockaddr_in addr{};
  [[nodiscard]] bool valid() const { return addr.sin_family == AF_INET; }
  [[nodiscard]] std::uint16_t port() const;
  [[nodiscard]] std::uint32_t ipv4() const;    // host order
  [[nodiscard]] std::string toString() const;  // "a.b.c.d:port" (allocates; not for the RT path)
  bool operator==(const UdpEndpoint& o) const { return port() == o.port() && ipv4() == o.ipv4(); }
  /// Parses "a.b.c.d" (numeric only: no DNS on a robot network) + port; throws host::ConfigError-like
  /// host::Error naming the text.
  static UdpEndpoint parse(const std::string& address, std::uint16_t port);
};

class UdpSocket {
 public:
  /// Binds address:port (port 0 = ephemeral). Throws host::SystemError naming the address.
  UdpSocket(const std::string& bind_address, std::uint16_t port);
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  [[nodiscard]] std::uint16_t localPort() const { return local_port_; }
  [[nodiscard]] int fd() const { return fd_; }

  /// Waits until a datagram arrives or `timeout_ns` passes (≤ 0: do not wait). Returns the datagram
  /// length (it may exceed buf.size(): then it was truncated), 0 on timeout, −1 on error (errno).
  /// `arrival_ns` (optional): when the kernel received the datagram, on the CLOCK_MONOTONIC scale
  /// (SO_TIMESTAMPNS; falls back to the time of the read) — independent of when this thread woke up.
  long receive(std::span<std::uint8_t> buf, UdpEndpoint& from, std::int64_t timeout_ns,
               std::int64_t* arrival_ns = nullptr);
  /// Sends one datagram; returns false on error (errno), e.g. ECONNREFUSED/ENOBUFS.
  bool send(std::span<const std::uint8_t> data, const UdpEndpoint& to);

 private:
  int fd_ = -1;
  std::uint16_t local_port_ = 0;
};

/// CLOCK_MONOTONIC in nanoseconds.
std::int64_t monotonicNs();
/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns` (retries on EINTR).
void sleepUntilNs(std::int64_t deadline_ns);
/// Best effort: SCHED_FIFO at `priority` (1..99) for the calling thread; false if not permitted.
bool setRealtimePriority(int priority);

}  // namespace selftouch::fri
