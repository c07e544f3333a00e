// Clock bring-up (RM0090 §6/§7). Every ready-bit wait is bounded (QEMU's RCC reads 0).
#include "selftouch/board/clock.hpp"

namespace selftouch::board::clock {
namespace {

constexpr std::uint32_t kRccBase = 0x40023800u;
constexpr std::uint32_t kFlashBase = 0x40023c00u;
volatile std::uint32_t& reg(std::uint32_t address) {
  return *reinterpret_cast<volatile std::uint32_t*>(address);
}
volatile std::uint32_t& rccCr() { return reg(kRccBase + 0x00); }
volatile std::uint32_t& rccPllcfgr() { return reg(kRccBase + 0x04); }
volatile std::uint32_t& rccCfgr() { return reg(kRccBase + 0x08); }
volatile std::uint32_t& rccApb1enr() { return reg(kRccBase + 0x40); }
volatile std::uint32_t& flashAcr() { return reg(kFlashBase + 0x00); }
volatile std::uint32_t& pwrCr() { return reg(0x40007000u); }

constexpr std::uint32_t kHseOn = 1u << 16;
constexpr std::uint32_t kHseRdy = 1u << 17;
constexpr std::uint32_t kPllOn = 1u << 24;
constexpr std::uint32_t kPllRdy = 1u << 25;
constexpr std::uint32_t kPllSrcHse = 1u << 22;
constexpr std::uint32_t kSwPll = 2u;
constexpr std::uint32_t kSwsMask = 3u << 2;
constexpr std::uint32_t kSwsPll = 2u << 2;

// PLLCFGR fields: M [5:0], N [14:6], P [17:16] as (P/2 − 1), Q [27:24].
constexpr std::uint32_t kPllcfgr =
    kPllM | (kPllN << 6) | (((kPllP / 2) - 1) << 16) | kPllSrcHse | (kPllQ << 24);
// CFGR: HPRE /1, PPRE1 /4 (0b101 at [12:10]), PPRE2 /2 (0b100 at [15:13]).
constexpr std::uint32_t kCfgrPrescalers = (5u << 10) | (4u << 13);
// ACR: latency, prefetch, instruction and data caches.
constexpr std::uint32_t kAcr = kFlashWaitStates | (1u << 8) | (1u << 9) | (1u << 10);

bool waitFor(volatile std::uint32_t& r, std::uint32_t mask, std::uint32_t value) {
  for (std::uint32_t i = 0; i < kReadyTimeoutIterations; ++i) {
    if ((r & mask) == value) return true;
  }
  return false;
}

}  // namespace

Status bringUp() {
  rccCr() = rccCr() | kHseOn;
  if (!waitFor(rccCr(), kHseRdy, kHseRdy)) return StatusCode::kDeadlineExceeded;  // stay on HSI
  rccApb1enr() = rccApb1enr() | (1u << 28);                                       // PWREN
  pwrCr() = pwrCr() | (1u << 14);                                                 // VOS: scale 1 for 168 MHz
  rccCfgr() = (rccCfgr() & ~0xfcf0u) | kCfgrPrescalers;
  rccPllcfgr() = kPllcfgr;
  rccCr() = rccCr() | kPllOn;
  if (!waitFor(rccCr(), kPllRdy, kPllRdy)) return StatusCode::kDeadlineExceeded;
  flashAcr() = kAcr;
  if (!waitFor(flashAcr(), 0xfu, kFlashWaitStates)) return StatusCode::kDeadlineExceeded;
  rccCfgr() = (rccCfgr() & ~3u) | kSwPll;
  if (!waitFor(rccCfgr(), kSwsMask, kSwsPll)) return StatusCode::kDeadlineExceeded;
  return Status::ok();
}

}  // namespace selftouch::board::clock
