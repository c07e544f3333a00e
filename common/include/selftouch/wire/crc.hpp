// CRCs of the wire protocol (docs/protocol.md, "Integrity checks").
//
// CRC-32C (Castagnoli), protects every USB stream message:
//   width 32, poly 0x1EDC6F41 (reflected 0x82F63B78), init 0xFFFFFFFF, refin = refout = true,
//   xorout 0xFFFFFFFF, check("123456789") = 0xE3069283.
//   Table-driven, slice-by-8 (8 KiB of constant tables) everywhere; on x86-64 hosts whose CPU has
//   SSE4.2 the same function uses the `crc32` instruction (bit-identical result, chosen at run time).
//
// CRC-8/SAE-J1850, the end-to-end check of the CAN frames (as AUTOSAR E2E profile 1 uses it):
//   width 8, poly 0x1D, init 0xFF, refin = refout = false, xorout 0xFF, check("123456789") = 0x4B.
//
// Incremental use: state = kCrc32cInit; state = crc32cUpdate(state, part)...; crc = crc32cFinal(state).
// All functions are pure, reentrant and real-time safe (no heap, bounded time).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace selftouch::wire {

inline constexpr std::uint32_t kCrc32cInit = 0xFFFFFFFFu;
inline constexpr std::uint32_t kCrc32cXorOut = 0xFFFFFFFFu;
inline constexpr std::uint32_t kCrc32cPolyReflected = 0x82F63B78u;
inline constexpr std::uint32_t kCrc32cCheck = 0xE3069283u;

/// Feeds `size` bytes into a running (not yet finalised) CRC-32C state.
std::uint32_t crc32cUpdate(std::uint32_t state, const std::uint8_t* data, std::size_t size);
inline std::uint32_t crc32cUpdate(std::uint32_t state, std::span<const std::uint8_t> data) {
  return crc32cUpdate(state, data.data(), data.size());
}
/// The portable slice-by-8 implementation (what the firmware runs); crc32cUpdate() equals it.
std::uint32_t crc32cUpdatePortable(std::uint32_t state, const std::uint8_t* data, std::size_t size);
/// True when crc32cUpdate() uses a hardware CRC-32C instruction on this machine.
bool crc32cIsHardwareAccelerated();
constexpr std::uint32_t crc32cFinal(std::uint32_t state) { return state ^ kCrc32cXorOut; }
/// One-shot CRC-32C of `data`.
inline std::uint32_t crc32c(std::span<const std::uint8_t> data) {
  return crc32cFinal(crc32cUpdate(kCrc32cInit, data));
}

inline constexpr std::uint8_t kCrc8Init = 0xFFu;
inline constexpr std::uint8_t kCrc8XorOut = 0xFFu;
inline constexpr std::uint8_t kCrc8Poly = 0x1Du;
inline constexpr std::uint8_t kCrc8Check = 0x4Bu;

std::uint8_t crc8Update(std::uint8_t state, const std::uint8_t* data, std::size_t size);
constexpr std::uint8_t crc8Final(std::uint8_t state) {
  return static_cast<std::uint8_t>(state ^ kCrc8XorOut);
}
inline std::uint8_t crc8(std::span<const std::uint8_t> data) {
  return crc8Final(crc8Update(kCrc8Init, data.data(), data.size()));
}

}  // namespace selftouch::wire
