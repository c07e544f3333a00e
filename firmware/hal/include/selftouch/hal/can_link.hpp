// Classic CAN link (bxCAN on the STM32, SocketCAN or an in-memory bus in firmware/sim).
//
// Contexts: MAIN LOOP only; non-blocking. The core keeps its own software TX queue (fw::CanTxQueue)
// in front of send() so that a busy bus never blocks the scan.
#pragma once

#include <array>
#include <cstdint>

#include "selftouch/status.hpp"

namespace selftouch::hal {

/// Same fields as wire::CanFrame (the board copies them into/out of the mailboxes).
struct CanFrame {
  std::uint32_t id = 0;   // 11-bit standard id (or 29-bit when extended)
  bool extended = false;  // IDE
  bool remote = false;    // RTR
  std::uint8_t dlc = 0;   // 0..8
  std::array<std::uint8_t, 8> data{};
  constexpr bool operator==(const CanFrame&) const = default;
};

class CanLink {
 public:
  /// Hands one frame to a hardware mailbox. kResourceExhausted when all mailboxes are busy,
  /// kUnavailable when the controller is bus-off or not started. Never blocks.
  [[nodiscard]] virtual Status send(const CanFrame& frame) = 0;
  /// Takes one received frame (after the hardware filter); false when none is pending.
  [[nodiscard]] virtual bool receive(CanFrame& out) = 0;

 protected:
  ~CanLink() = default;
};

}  // namespace selftouch::hal
