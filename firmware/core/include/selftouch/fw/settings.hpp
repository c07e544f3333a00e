// The persisted settings blob: configuration + calibration, versioned and CRC-protected.
//
// Layout (little-endian, docs/firmware.md "Settings blob"):
//   off  size  field
//     0     4  magic "STS1" (0x53 0x54 0x53 0x31)
//     4     2  format version (kSettingsVersion)
//     6     2  payload length n
//     8     n  payload: configuration (kConfigBytes) then calibration (kCalibrationBytes)
//   8+n     4  CRC-32C (wire/crc.hpp) over bytes [0, 8+n)
// A blob with a bad magic, version, length or CRC is rejected as a whole (kDataLoss /
// kUnimplemented): the device then keeps its defaults, it never half-applies a blob.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "selftouch/fw/calibration.hpp"
#include "selftouch/status.hpp"
#include "selftouch/wire/commands.hpp"

namespace selftouch::fw {

inline constexpr std::uint16_t kSettingsVersion = 1;

/// What is persisted besides the calibration.
struct PersistedConfig {
  bool inverted = true;
  std::uint16_t threshold = 12;
  std::uint16_t raw_decimation = 19;  // raw frames at 100 Hz at the 1.9 kHz scan rate
  wire::StreamMode mode = wire::StreamMode::kFeatures;
  bool cop_correction = true;
  bool calibrated = false;  // the calibration came from a calibration procedure
  constexpr bool operator==(const PersistedConfig&) const = default;
};

struct Settings {
  PersistedConfig config{};
  Calibration calibration = Calibration::identity();
  constexpr bool operator==(const Settings&) const = default;
};

inline constexpr std::size_t kSettingsHeaderBytes = 8;
inline constexpr std::size_t kConfigBytes = 8;
inline constexpr std::size_t kCalibrationBytes =
    geometry::kTaxels * 4 + kLutKnots * 2 + 2 * kCorrPressureBins * kCorrPhaseBins * 2 + 2;
inline constexpr std::size_t kSettingsPayloadBytes = kConfigBytes + kCalibrationBytes;
inline constexpr std::size_t kSettingsBlobBytes = kSettingsHeaderBytes + kSettingsPayloadBytes + 4;

/// Serialises into `out` (at least kSettingsBlobBytes); returns the size written.
[[nodiscard]] Result<std::size_t> encodeSettings(const Settings& settings, std::span<std::uint8_t> out);
/// Parses and checks a blob. kDataLoss (magic/CRC/length), kUnimplemented (other format version),
/// kOutOfRange (a field outside its range, e.g. a COP correction beyond ±kMaxCopCorrectionUm).
[[nodiscard]] Result<Settings> decodeSettings(std::span<const std::uint8_t> blob);

}  // namespace selftouch::fw
