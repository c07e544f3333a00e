// Persistent storage of the settings blob (a flash sector on the STM32, memory in firmware/sim).
//
// The blob's format (magic, version, length, CRC-32, calibration, configuration) is owned by the
// core (fw::Settings); the store only keeps bytes. Contexts: MAIN LOOP only. store() may take
// milliseconds on flash (erase + program); the core only calls it on an explicit command, with
// scanning stopped or tolerating the overruns it causes (they are counted).
#pragma once

#include <cstddef>
#include <cstdint>

#include "selftouch/status.hpp"

namespace selftouch::hal {

class SettingsStore {
 public:
  /// Largest blob the store can hold.
  [[nodiscard]] virtual std::size_t capacity() const = 0;
  /// Copies the stored blob into `out`; sets `size`. kUnavailable when nothing was ever stored,
  /// kOutOfRange when `out_capacity` is too small.
  [[nodiscard]] virtual Status load(std::uint8_t* out, std::size_t out_capacity, std::size_t& size) = 0;
  /// Replaces the stored blob. kOutOfRange when larger than capacity(); kInternal on a write error.
  [[nodiscard]] virtual Status store(const std::uint8_t* data, std::size_t size) = 0;

 protected:
  ~SettingsStore() = default;
};

}  // namespace selftouch::hal
