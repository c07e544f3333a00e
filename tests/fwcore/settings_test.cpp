#include "selftouch/fw/settings.hpp"

#include <gtest/gtest.h>

#include <array>

#include "selftouch/wire/byte_order.hpp"
#include "selftouch/wire/crc.hpp"

namespace selftouch::fw {
namespace {

Settings sample() {
  Settings s;
  s.config.inverted = false;
  s.config.threshold = 33;
  s.config.raw_decimation = 7;
  s.config.mode = wire::StreamMode::kFeaturesAndRaw;
  s.config.calibrated = true;
  for (int i = 0; i < 256; ++i) {
    s.calibration.gain_q12[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(3000 + i);
    s.calibration.offset[static_cast<std::size_t>(i)] = static_cast<std::int16_t>(i - 128);
  }
  for (int k = 0; k < kLutKnots; ++k)
    s.calibration.lut[static_cast<std::size_t>(k)] = static_cast<std::uint16_t>(k * 70);
  s.calibration.cop_corr_x_um[1][3] = -1234;
  s.calibration.cop_corr_y_um[3][31] = 999;
  s.calibration.threshold_at_calibration = 12;
  return s;
}

TEST(Settings, RoundTripsAndHasTheDocumentedHeader) {
  std::array<std::uint8_t, kSettingsBlobBytes> blob{};
  const auto n = encodeSettings(sample(), blob);
  ASSERT_TRUE(n.isOk());
  EXPECT_EQ(n.value(), kSettingsBlobBytes);
  // Golden header: "STS1", version 1, payload length (LE).
  EXPECT_EQ(blob[0], 0x53);
  EXPECT_EQ(blob[1], 0x54);
  EXPECT_EQ(blob[2], 0x53);
  EXPECT_EQ(blob[3], 0x31);
  EXPECT_EQ(blob[4], 0x01);
  EXPECT_EQ(blob[5], 0x00);
  EXPECT_EQ(blob[6] | (blob[7] << 8), static_cast<int>(kSettingsPayloadBytes));
  // Config bytes: flags (correction | calibrated = 6), mode 1, threshold 33, decimation 7.
  EXPECT_EQ(blob[8], 0x06);
  EXPECT_EQ(blob[9], 0x01);
  EXPECT_EQ(blob[10], 33);
  EXPECT_EQ(blob[12], 7);
  const auto back = decodeSettings(blob);
  ASSERT_TRUE(back.isOk());
  EXPECT_EQ(back.value(), sample());
}

TEST(Settings, RejectsCorruptionVersionAndRangeErrors) {
  std::array<std::uint8_t, kSettingsBlobBytes> blob{};
  ASSERT_TRUE(encodeSettings(sample(), blob).isOk());
  for (std::size_t pos : {std::size_t{0}, std::size_t{9}, std::size_t{500}, kSettingsBlobBytes - 1}) {
    auto bad = blob;
    bad[pos] ^= 0x10;
    EXPECT_EQ(decodeSettings(bad).status().code(), StatusCode::kDataLoss) << pos;
  }
  EXPECT_EQ(decodeSettings(std::span<const std::uint8_t>(blob.data(), 100)).status().code(),
            StatusCode::kDataLoss);
  // Another format version with a valid CRC.
  auto v2 = blob;
  v2[4] = 2;
  const std::size_t body = kSettingsBlobBytes - 4;
  const std::uint32_t crc = wire::crc32c(std::span<const std::uint8_t>(v2.data(), body));
  wire::putU32(&v2[body], crc);
  EXPECT_EQ(decodeSettings(v2).status().code(), StatusCode::kUnimplemented);
  // A correction beyond the documented bound.
  Settings s = sample();
  s.calibration.cop_corr_x_um[0][0] = kMaxCopCorrectionUm + 1;
  ASSERT_TRUE(encodeSettings(s, blob).isOk());
  EXPECT_EQ(decodeSettings(blob).status().code(), StatusCode::kOutOfRange);
  std::array<std::uint8_t, 10> small{};
  EXPECT_EQ(encodeSettings(sample(), small).status().code(), StatusCode::kResourceExhausted);
}

}  // namespace
}  // namespace selftouch::fw
