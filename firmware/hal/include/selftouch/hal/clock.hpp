// Microsecond clock (free-running, monotonic, never wraps in practice: 64 bits).
//
// Contexts: nowUs() may be called from interrupt handlers and the main loop; it never blocks.
// On the STM32 it is a 32-bit timer at 1 MHz extended to 64 bits; in firmware/sim it is set by the
// simulation.
#pragma once

#include <cstdint>

namespace selftouch::hal {

class Clock {
 public:
  [[nodiscard]] virtual std::uint64_t nowUs() const = 0;

 protected:
  ~Clock() = default;
};

}  // namespace selftouch::hal
