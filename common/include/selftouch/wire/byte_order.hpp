// Explicit little-endian load/store helpers for the wire codecs.
//
// Every multi-byte field on the wire is little-endian and is written and read one byte at a time
// through these helpers — never by copying a (packed) struct onto the wire. Compilers turn them into
// single (unaligned) loads/stores on little-endian targets (x86-64, Cortex-M4). The file formats
// (firmware/sim replay, host/sensor recording) use the same helpers.
#pragma once

#include <cstdint>

namespace selftouch::wire {

constexpr void putU8(std::uint8_t* p, std::uint8_t v) { p[0] = v; }
constexpr void putU16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
constexpr void putU32(std::uint8_t* p, std::uint32_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
  p[2] = static_cast<std::uint8_t>(v >> 16);
  p[3] = static_cast<std::uint8_t>(v >> 24);
}
constexpr void putU64(std::uint8_t* p, std::uint64_t v) {
  putU32(p, static_cast<std::uint32_t>(v));
  putU32(p + 4, static_cast<std::uint32_t>(v >> 32));
}
constexpr void putI16(std::uint8_t* p, std::int16_t v) { putU16(p, static_cast<std::uint16_t>(v)); }
constexpr void putI32(std::uint8_t* p, std::int32_t v) { putU32(p, static_cast<std::uint32_t>(v)); }
constexpr void putI64(std::uint8_t* p, std::int64_t v) { putU64(p, static_cast<std::uint64_t>(v)); }

constexpr std::uint8_t getU8(const std::uint8_t* p) { return p[0]; }
constexpr std::uint16_t getU16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
constexpr std::uint32_t getU32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
constexpr std::uint64_t getU64(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(getU32(p)) | (static_cast<std::uint64_t>(getU32(p + 4)) << 32);
}
constexpr std::int16_t getI16(const std::uint8_t* p) { return static_cast<std::int16_t>(getU16(p)); }
constexpr std::int32_t getI32(const std::uint8_t* p) { return static_cast<std::int32_t>(getU32(p)); }
constexpr std::int64_t getI64(const std::uint8_t* p) { return static_cast<std::int64_t>(getU64(p)); }

}  // namespace selftouch::wire
