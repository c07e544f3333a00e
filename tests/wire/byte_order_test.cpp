// Little-endian helpers: golden bytes for every width, sign round trips, and compile-time use.
#include "selftouch/wire/byte_order.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <limits>

namespace selftouch::wire {
namespace {

TEST(ByteOrderTest, GoldenBytesForEveryWidth) {
  std::array<std::uint8_t, 8> b{};
  putU16(b.data(), 0x1234u);
  EXPECT_EQ(b[0], 0x34);
  EXPECT_EQ(b[1], 0x12);
  putU32(b.data(), 0x12345678u);
  EXPECT_EQ(b, (std::array<std::uint8_t, 8>{0x78, 0x56, 0x34, 0x12, 0, 0, 0, 0}));
  putU64(b.data(), 0x0123456789ABCDEFull);
  EXPECT_EQ(b, (std::array<std::uint8_t, 8>{0xEF, 0xCD, 0xAB, 0x89, 0x67, 0x45, 0x23, 0x01}));
  EXPECT_EQ(getU64(b.data()), 0x0123456789ABCDEFull);
  EXPECT_EQ(getU32(b.data() + 4), 0x01234567u);
  EXPECT_EQ(getU16(b.data() + 6), 0x0123u);
}

TEST(ByteOrderTest, SignedValuesRoundTrip) {
  std::array<std::uint8_t, 8> b{};
  for (const std::int64_t v : {std::int64_t{0}, std::int64_t{-1}, std::numeric_limits<std::int64_t>::min(),
                               std::numeric_limits<std::int64_t>::max(), std::int64_t{-1234567890123}}) {
    putI64(b.data(), v);
    EXPECT_EQ(getI64(b.data()), v);
  }
  putI64(b.data(), -2);
  EXPECT_EQ(b, (std::array<std::uint8_t, 8>{0xFE, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF}));
  putI32(b.data(), -123456);
  EXPECT_EQ(getI32(b.data()), -123456);
  putI16(b.data(), -300);
  EXPECT_EQ(getI16(b.data()), -300);
}

constexpr std::uint64_t roundTripU64(std::uint64_t v) {
  std::uint8_t b[8] = {};
  putU64(b, v);
  return getU64(b);
}
static_assert(roundTripU64(0xFEDCBA9876543210ull) == 0xFEDCBA9876543210ull);

}  // namespace
}  // namespace selftouch::wire
