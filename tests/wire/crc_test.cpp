#include "selftouch/wire/crc.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

namespace selftouch::wire {
namespace {

const std::vector<std::uint8_t> kCheckInput = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};

// Bit-at-a-time reference straight from the parameter set (independent of the table code).
std::uint32_t crc32cBitwise(const std::vector<std::uint8_t>& data) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t b : data) {
    c ^= b;
    for (int i = 0; i < 8; ++i) c = (c & 1u) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
  }
  return c ^ 0xFFFFFFFFu;
}

TEST(WireCrc, Crc32cCheckValue) {
  EXPECT_EQ(crc32c(kCheckInput), 0xE3069283u);  // the catalogue check value of CRC-32C
  EXPECT_EQ(kCrc32cCheck, 0xE3069283u);
  EXPECT_EQ(crc32c(std::span<const std::uint8_t>()), 0x00000000u);
}

TEST(WireCrc, PortableCheckValue) {
  EXPECT_EQ(crc32cFinal(crc32cUpdatePortable(kCrc32cInit, kCheckInput.data(), kCheckInput.size())),
            0xE3069283u);
  RecordProperty("hardware_crc32c", crc32cIsHardwareAccelerated() ? "yes" : "no");
}

TEST(WireCrc, Crc8CheckValue) {
  EXPECT_EQ(crc8(kCheckInput), 0x4Bu);  // the catalogue check value of CRC-8/SAE-J1850
}

TEST(WireCrc, SliceBy8MatchesBitwiseForEveryLengthAndAlignment) {
  std::mt19937 rng(1234);
  std::vector<std::uint8_t> data(600);
  for (auto& b : data) b = static_cast<std::uint8_t>(rng());
  for (std::size_t offset = 0; offset < 8; ++offset) {
    for (std::size_t len = 0; len + offset <= 200; ++len) {
      std::vector<std::uint8_t> part(data.begin() + static_cast<std::ptrdiff_t>(offset),
                                     data.begin() + static_cast<std::ptrdiff_t>(offset + len));
      const std::uint32_t expected = crc32cBitwise(part);
      ASSERT_EQ(crc32c(std::span<const std::uint8_t>(data.data() + offset, len)), expected)
          << "offset " << offset << " len " << len;
      ASSERT_EQ(crc32cFinal(crc32cUpdatePortable(kCrc32cInit, data.data() + offset, len)), expected)
          << "portable, offset " << offset << " len " << len;
    }
  }
}

TEST(WireCrc, IncrementalEqualsOneShot) {
  std::mt19937 rng(99);
  std::vector<std::uint8_t> data(530);
  for (auto& b : data) b = static_cast<std::uint8_t>(rng());
  const std::uint32_t whole = crc32c(data);
  for (std::size_t split = 0; split <= data.size(); split += 7) {
    std::uint32_t s = crc32cUpdate(kCrc32cInit, data.data(), split);
    s = crc32cUpdate(s, data.data() + split, data.size() - split);
    ASSERT_EQ(crc32cFinal(s), whole) << split;
  }
}

TEST(WireCrc, DetectsEverySingleBitFlip) {
  std::vector<std::uint8_t> data(64, 0x5A);
  const std::uint32_t good = crc32c(data);
  for (std::size_t bit = 0; bit < data.size() * 8; ++bit) {
    data[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    ASSERT_NE(crc32c(data), good);
    data[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
  }
}

}  // namespace
}  // namespace selftouch::wire
