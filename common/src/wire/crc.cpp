#include "selftouch/wire/crc.hpp"

#include <array>
#include <cstring>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <nmmintrin.h>
#define SELFTOUCH_CRC32C_X86_HW 1
#endif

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

#if defined(SELFTOUCH_CRC32C_X86_HW)
// SSE4.2 `crc32` computes exactly this CRC (reflected 0x82F63B78, no init/xorout applied), 8 bytes
// per instruction. Host-only optimisation: the MCU build never compiles it.
__attribute__((target("sse4.2"))) std::uint32_t crc32cHardware(std::uint32_t state, const std::uint8_t* data,
                                                               std::size_t size) {
  std::uint64_t c = state;
  while (size >= 8) {
    std::uint64_t word;
    std::memcpy(&word, data, sizeof word);
    c = _mm_crc32_u64(c, word);
    data += 8;
    size -= 8;
  }
  auto c32 = static_cast<std::uint32_t>(c);
  if (size >= 4) {
    std::uint32_t word;
    std::memcpy(&word, data, sizeof word);
    c32 = _mm_crc32_u32(c32, word);
    data += 4;
    size -= 4;
  }
  while (size-- > 0) c32 = _mm_crc32_u8(c32, *data++);
  return c32;
}

bool detectSse42() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("sse4.2") != 0;
}
// Before this initialiser has run (static initialisation order) the portable path is used: same result.
const bool kHaveSse42 = detectSse42();
#endif

}  // namespace

bool crc32cIsHardwareAccelerated() {
#if defined(SELFTOUCH_CRC32C_X86_HW)
  return kHaveSse42;
#else
  return false;
#endif
}

std::uint32_t crc32cUpdate(std::uint32_t state, const std::uint8_t* data, std::size_t size) {
#if defined(SELFTOUCH_CRC32C_X86_HW)
  if (kHaveSse42) return crc32cHardware(state, data, size);
#endif
  return crc32cUpdatePortable(state, data, size);
}

std::uint32_t crc32cUpdatePortable(std::uint32_t state, const std::uint8_t* data, std::size_t size) {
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
