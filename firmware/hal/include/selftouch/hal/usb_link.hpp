// USB link of the vendor interface: bulk IN (device → host stream) and bulk OUT (host → device
// commands). Implemented by the USB device stack (firmware/core/usb) on real hardware / USB/IP and
// by an in-memory link in firmware/sim.
//
// Contexts: all functions from the MAIN LOOP only; none blocks. The implementation owns its (static)
// buffers; the USB interrupt only moves data between those buffers and the endpoints.
#pragma once

#include <cstddef>
#include <cstdint>

#include "selftouch/status.hpp"

namespace selftouch::hal {

class UsbLink {
 public:
  /// True while the host has configured the device and the stream interface is usable.
  [[nodiscard]] virtual bool connected() const = 0;
  /// Queues `size` bytes (one encoded message) for bulk IN, all or nothing. Returns
  /// kResourceExhausted when there is not enough space (the caller counts the drop),
  /// kUnavailable when not connected, kInvalidArgument when size exceeds writeCapacity().
  [[nodiscard]] virtual Status write(const std::uint8_t* data, std::size_t size) = 0;
  /// Bytes write() would accept right now.
  [[nodiscard]] virtual std::size_t writeSpace() const = 0;
  /// Largest message write() accepts at all.
  [[nodiscard]] virtual std::size_t writeCapacity() const = 0;
  /// Copies up to `capacity` received bulk OUT bytes into `out`; returns how many (0 when none).
  /// Bytes are a stream: a command may arrive split across calls.
  [[nodiscard]] virtual std::size_t read(std::uint8_t* out, std::size_t capacity) = 0;

 protected:
  ~UsbLink() = default;
};

}  // namespace selftouch::hal
