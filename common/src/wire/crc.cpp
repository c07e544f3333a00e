#include "selftouch/wire/crc.hpp"

#include <array>

#include "selftouch/wire/byte_order.hpp"

namespace selftouch::wire {
namespace {

using Crc32Tables = std::array<std::array<std::uint32_t, 256>, 8>;

// Slice-by-8 tables: t[0] is the classic byte table; t[k][b] advances t[k−1][b] by one zero byte.
constexpr Crc32Tables makeCrc32cTables() {
  Crc32Tables t{};
  for (std::uint32_t b = 0; b < 256; ++b) {
    std::uint32_t c = b;
    for (int i = 0; i < 8; ++i) c = (c & 1u) ? (c >> 1) ^ kCrc32cPolyReflected : c >> 1;
    t[0][b] = c;
  }
  for (std::size_t k = 1; k < 8; ++k) {
    for (std::size_t b = 0; b < 256; ++b) t[k][b] = (t[k - 1][b] >> 8) ^ t[0][t[k - 1][b] & 0xFFu];
  }
  return t;
}
constexpr Crc32Tables kCrc32cTables = makeCrc32cTables();
static_assert(kCrc32cTables[0][1] == 0xF26B8303u);  // first non-zero entry of the CRC-32C table

constexpr std::array<std::uint8_t, 256> makeCrc8Table() {
  std::array<std::uint8_t, 256> t{};
  for (unsigned b = 0; b < 256; ++b) {
    unsigned c = b;
    for (int i = 0; i < 8; ++i) c = (c & 0x80u) ? ((c << 1) ^ kCrc8Poly) : (c << 1);
    t[b] = static_cast<std::uint8_t>(c);
  }
  return t;
}
constexpr std::array<std::uint8_t, 256> kCrc8Table = makeCrc8Table();

}  // namespace

std::uint32_t crc32cUpdate(std::uint32_t state, const std::uint8_t* data, std::size_t size) {
  const auto& t = kCrc32cTables;
  std::uint32_t c = state;
  while (size >= 8) {
    const std::uint32_t lo = getU32(data) ^ c;
    const std::uint32_t hi = getU32(data + 4);
    c = t[7][lo & 0xFFu] ^ t[6][(lo >> 8) & 0xFFu] ^ t[5][(lo >> 16) & 0xFFu] ^ t[4][lo >> 24] ^
        t[3][hi & 0xFFu] ^ t[2][(hi >> 8) & 0xFFu] ^ t[1][(hi >> 16) & 0xFFu] ^ t[0][hi >> 24];
    data += 8;
    size -= 8;
  }
  while (size-- > 0) c = (c >> 8) ^ t[0][(c ^ *data++) & 0xFFu];
  return c;
}

std::uint8_t crc8Update(std::uint8_t state, const std::uint8_t* data, std::size_t size) {
  std::uint8_t c = state;
  for (std::size_t i = 0; i < size; ++i) c = kCrc8Table[static_cast<std::uint8_t>(c ^ data[i])];
  return c;
}

}  // namespace selftouch::wire
