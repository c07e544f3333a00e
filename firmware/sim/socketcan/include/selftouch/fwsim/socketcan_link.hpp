// hal::CanLink over a Linux SocketCAN raw socket, so a simulated board (fw::Device + the frame
// simulator, host build) streams on a real CAN interface (vcan0 in the kernel tests, can0 with an
// adapter). Host only: this is the sim HAL's counterpart of the board's bxCAN driver.
//
// send() never blocks: a full socket/qdisc queue gives kResourceExhausted (the core's CanTxQueue
// keeps the frame and retries at the next poll), an interface that is down gives kUnavailable.
// receive() never blocks; the kernel filter passes only the node's command id (so the board does
// not see its own traffic), unless `all_frames` is set.
//
// Contexts: the simulated board's main loop (one thread). Errors: the constructor throws
// std::runtime_error naming the interface.
#pragma once

#include <cstdint>
#include <string>

#include "selftouch/hal/can_link.hpp"

namespace selftouch::fwsim {

struct SocketCanLinkCounters {
  std::uint64_t sent = 0;
  std::uint64_t send_busy = 0;    // kResourceExhausted (queue full; retried by the core)
  std::uint64_t send_failed = 0;  // kUnavailable / kInvalidArgument
  std::uint64_t received = 0;
  std::uint64_t receive_errors = 0;  // recv() failures other than "nothing pending"
};

class SocketCanLink final : public hal::CanLink {
 public:
  /// Binds a raw socket to `iface`. `command_id`: the only id received (-1 with all_frames).
  SocketCanLink(const std::string& iface, std::uint32_t command_id, bool all_frames = false);
  SocketCanLink(const SocketCanLink&) = delete;
  SocketCanLink& operator=(const SocketCanLink&) = delete;
  ~SocketCanLink();

  [[nodiscard]] Status send(const hal::CanFrame& frame) override;
  [[nodiscard]] bool receive(hal::CanFrame& out) override;

  [[nodiscard]] const SocketCanLinkCounters& counters() const { return counters_; }
  [[nodiscard]] int fd() const { return fd_; }

 private:
  int fd_ = -1;
  SocketCanLinkCounters counters_{};
};

}  // namespace selftouch::fwsim
