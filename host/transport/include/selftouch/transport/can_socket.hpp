// A raw SocketCAN socket (PF_CAN, SOCK_RAW, CAN_RAW) bound to one interface: classic and CAN FD
// frames, kernel receive filters, error frames, SO_TIMESTAMP receive times and the kernel's
// per-socket drop counter (SO_RXQ_OVFL).
//
// Threads: one thread receives, any one thread sends (the kernel serialises them); wake() may be
// called from any thread to end a waiting receive(). Errors: the constructor throws DeviceError
// naming the interface ("no such CAN interface", "address family not supported: this kernel has no
// SocketCAN"); receive()/send() never throw and report through their return values.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "selftouch/status.hpp"
#include "selftouch/transport/can_log.hpp"

namespace selftouch::host {

/// One kernel receive filter: a frame passes when (frame_id & mask) == (id & mask), where both
/// include the flag bits CAN_EFF_FLAG (0x80000000) and CAN_RTR_FLAG (0x40000000) (linux/can.h).
struct CanFilter {
  std::uint32_t id = 0;
  std::uint32_t mask = 0;
  /// Exactly this 11-bit id as a data frame (extended and remote frames do not pass).
  static CanFilter standardDataFrame(std::uint32_t id11);
};

struct CanSocketOptions {
  bool fd_frames = true;               // CAN_RAW_FD_FRAMES: also receive/send CAN FD (MTU 72 interfaces)
  std::vector<CanFilter> filters;      // empty: receive every frame
  bool error_frames = true;            // CAN_RAW_ERR_FILTER = CAN_ERR_MASK: controller/bus errors
  bool receive_own = false;            // CAN_RAW_RECV_OWN_MSGS
  int receive_buffer_bytes = 4 << 20;  // SO_RCVBUFFORCE (root) or SO_RCVBUF (capped by rmem_max)
};

/// A received frame with its times.
struct CanReception {
  SocketCanFrame frame;
  std::int64_t wall_time_us = 0;  // kernel receive time, CLOCK_REALTIME (SO_TIMESTAMP), candump's
  std::int64_t host_time_ns = 0;  // the same instant on monotonicNowNs()'s clock
};

class CanSocket {
 public:
  /// Opens and binds; throws DeviceError naming the interface.
  CanSocket(const std::string& iface, const CanSocketOptions& options);
  CanSocket(const CanSocket&) = delete;
  CanSocket& operator=(const CanSocket&) = delete;
  ~CanSocket();

  enum class Wait : std::uint8_t { kFrame, kTimeout, kWoken, kError };
  /// Waits up to `timeout` for one frame (non-blocking when zero). kError: the interface went down
  /// or vanished (errno in lastErrno()); the caller may reopen.
  Wait receive(CanReception& out, std::chrono::milliseconds timeout);
  /// Ends a receive() that is waiting (or the next one) with kWoken.
  void wake();

  /// Non-blocking send. kResourceExhausted when the socket/qdisc queue is full (ENOBUFS, EAGAIN),
  /// kInvalidArgument for a frame the interface cannot carry (FD on a classic MTU), kUnavailable when
  /// the interface is down.
  [[nodiscard]] Status send(const SocketCanFrame& frame);

  /// Frames the kernel dropped for this socket because its receive queue was full (SO_RXQ_OVFL).
  [[nodiscard]] std::uint32_t kernelDrops() const { return kernel_drops_; }
  [[nodiscard]] bool fdCapable() const { return fd_capable_; }
  [[nodiscard]] const std::string& iface() const { return iface_; }
  [[nodiscard]] int lastErrno() const { return last_errno_; }

 private:
  std::string iface_;
  int fd_ = -1;
  int wake_fd_ = -1;
  bool fd_capable_ = false;
  std::uint32_t kernel_drops_ = 0;
  int last_errno_ = 0;
};

}  // namespace selftouch::host
