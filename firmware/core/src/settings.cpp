#include "selftouch/fw/settings.hpp"

#include "selftouch/wire/byte_order.hpp"
#include "selftouch/wire/crc.hpp"

namespace selftouch::fw {
namespace {

constexpr std::uint8_t kMagic[4] = {0x53, 0x54, 0x53, 0x31};  // "STS1"

enum ConfigFlag : std::uint8_t { kInverted = 1, kCorrection = 2, kCalibrated = 4 };

}  // namespace

Result<std::size_t> encodeSettings(const Settings& s, std::span<std::uint8_t> out) {
  if (out.size() < kSettingsBlobBytes) return StatusCode::kResourceExhausted;
  std::uint8_t* p = out.data();
  for (int i = 0; i < 4; ++i) p[i] = kMagic[i];
  wire::putU16(p + 4, kSettingsVersion);
  wire::putU16(p + 6, static_cast<std::uint16_t>(kSettingsPayloadBytes));
  std::uint8_t* q = p + kSettingsHeaderBytes;
  const std::uint8_t flags = static_cast<std::uint8_t>((s.config.inverted ? kInverted : 0) |
                                                       (s.config.cop_correction ? kCorrection : 0) |
                                                       (s.config.calibrated ? kCalibrated : 0));
  wire::putU8(q + 0, flags);
  wire::putU8(q + 1, static_cast<std::uint8_t>(s.config.mode));
  wire::putU16(q + 2, s.config.threshold);
  wire::putU16(q + 4, s.config.raw_decimation);
  wire::putU16(q + 6, 0);  // reserved
  q += kConfigBytes;
  const Calibration& c = s.calibration;
  for (int i = 0; i < geometry::kTaxels; ++i, q += 4) {
    wire::putU16(q, c.gain_q12[static_cast<std::size_t>(i)]);
    wire::putI16(q + 2, c.offset[static_cast<std::size_t>(i)]);
  }
  for (int k = 0; k < kLutKnots; ++k, q += 2) wire::putU16(q, c.lut[static_cast<std::size_t>(k)]);
  for (int b = 0; b < kCorrPressureBins; ++b) {
    for (int j = 0; j < kCorrPhaseBins; ++j, q += 4) {
      wire::putI16(q, c.cop_corr_x_um[b][j]);
      wire::putI16(q + 2, c.cop_corr_y_um[b][j]);
    }
  }
  wire::putU16(q, c.threshold_at_calibration);
  q += 2;
  const auto body = static_cast<std::size_t>(q - p);
  wire::putU32(q, wire::crc32c(std::span<const std::uint8_t>(p, body)));
  return body + 4;
}

Result<Settings> decodeSettings(std::span<const std::uint8_t> blob) {
  if (blob.size() < kSettingsHeaderBytes + 4) return StatusCode::kDataLoss;
  const std::uint8_t* p = blob.data();
  for (int i = 0; i < 4; ++i) {
    if (p[i] != kMagic[i]) return StatusCode::kDataLoss;
  }
  const std::size_t n = wire::getU16(p + 6);
  if (kSettingsHeaderBytes + n + 4 > blob.size()) return StatusCode::kDataLoss;
  const std::uint32_t crc = wire::getU32(p + kSettingsHeaderBytes + n);
  if (crc != wire::crc32c(std::span<const std::uint8_t>(p, kSettingsHeaderBytes + n)))
    return StatusCode::kDataLoss;
  if (wire::getU16(p + 4) != kSettingsVersion) return StatusCode::kUnimplemented;
  if (n != kSettingsPayloadBytes) return StatusCode::kDataLoss;
  Settings s;
  const std::uint8_t* q = p + kSettingsHeaderBytes;
  const std::uint8_t flags = q[0];
  s.config.inverted = (flags & kInverted) != 0;
  s.config.cop_correction = (flags & kCorrection) != 0;
  s.config.calibrated = (flags & kCalibrated) != 0;
  if (q[1] > wire::kMaxStreamMode) return StatusCode::kOutOfRange;
  s.config.mode = static_cast<wire::StreamMode>(q[1]);
  s.config.threshold = wire::getU16(q + 2);
  s.config.raw_decimation = wire::getU16(q + 4);
  if (s.config.threshold > geometry::kAdcMax || s.config.raw_decimation == 0) return StatusCode::kOutOfRange;
  q += kConfigBytes;
  Calibration& c = s.calibration;
  for (int i = 0; i < geometry::kTaxels; ++i, q += 4) {
    c.gain_q12[static_cast<std::size_t>(i)] = wire::getU16(q);
    c.offset[static_cast<std::size_t>(i)] = wire::getI16(q + 2);
  }
  for (int k = 0; k < kLutKnots; ++k, q += 2) c.lut[static_cast<std::size_t>(k)] = wire::getU16(q);
  for (int b = 0; b < kCorrPressureBins; ++b) {
    for (int j = 0; j < kCorrPhaseBins; ++j, q += 4) {
      c.cop_corr_x_um[b][j] = wire::getI16(q);
      c.cop_corr_y_um[b][j] = wire::getI16(q + 2);
      if (c.cop_corr_x_um[b][j] > kMaxCopCorrectionUm || c.cop_corr_x_um[b][j] < -kMaxCopCorrectionUm ||
          c.cop_corr_y_um[b][j] > kMaxCopCorrectionUm || c.cop_corr_y_um[b][j] < -kMaxCopCorrectionUm) {
        return StatusCode::kOutOfRange;
      }
    }
  }
  c.threshold_at_calibration = wire::getU16(q);
  return s;
}

}  // namespace selftouch::fw
