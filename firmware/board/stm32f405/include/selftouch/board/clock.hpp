// Clock tree of the STM32F405: HSE 8 MHz → PLL → SYSCLK 168 MHz, AHB 168, APB1 42, APB2 84 MHz,
// PLL48CK 48 MHz (USB OTG FS). The dividers are computed and checked at compile time.
//
// Every wait on an RCC ready bit is bounded: QEMU's RCC is a stub that reads 0, so on QEMU the
// bring-up times out, leaves the core on the 16 MHz HSI and reports kDeadlineExceeded (QEMU's
// SysTick still runs at its modelled 168 MHz). On silicon it returns ok with the PLL selected.
#pragma once

#include <cstdint>

#include "selftouch/board/timing_plan.hpp"
#include "selftouch/status.hpp"

namespace selftouch::board::clock {

inline constexpr std::uint32_t kHseHz = 8'000'000;
inline constexpr std::uint32_t kPllM = 8;    // VCO input 1 MHz (must be 1..2 MHz)
inline constexpr std::uint32_t kPllN = 336;  // VCO 336 MHz (100..432 MHz)
inline constexpr std::uint32_t kPllP = 2;    // SYSCLK = VCO / 2
inline constexpr std::uint32_t kPllQ = 7;    // 48 MHz for USB
inline constexpr std::uint32_t kVcoInHz = kHseHz / kPllM;
inline constexpr std::uint32_t kVcoHz = kVcoInHz * kPllN;
inline constexpr std::uint32_t kSysclkHz = kVcoHz / kPllP;
inline constexpr std::uint32_t kPll48Hz = kVcoHz / kPllQ;
inline constexpr std::uint32_t kApb1Hz = kSysclkHz / 4;
inline constexpr std::uint32_t kApb2Hz = kSysclkHz / 2;
inline constexpr std::uint32_t kFlashWaitStates = 5;  // 2.7–3.6 V at 150–168 MHz (RM0090 Table 10)

static_assert(kVcoInHz >= 1'000'000 && kVcoInHz <= 2'000'000);
static_assert(kVcoHz >= 100'000'000 && kVcoHz <= 432'000'000);
static_assert(kSysclkHz == 168'000'000);
static_assert(kPll48Hz == 48'000'000, "USB OTG FS needs exactly 48 MHz");
static_assert(kApb1Hz <= 42'000'000 && kApb2Hz <= 84'000'000);

// The dividers above are the ones the constexpr search of timing_plan.hpp derives.
static_assert(kPllM == plan::kClock.pll_m && kPllN == plan::kClock.pll_n && kPllP == plan::kClock.pll_p &&
              kPllQ == plan::kClock.pll_q && kApb1Hz == plan::kClock.apb1Hz() &&
              kApb2Hz == plan::kClock.apb2Hz());
static_assert(kFlashWaitStates == plan::flashWaitStates(kSysclkHz));

/// Iterations each ready-bit wait may spin before giving up (≫ HSE start-up time on silicon).
inline constexpr std::uint32_t kReadyTimeoutIterations = 50'000;

/// Brings the clock tree up as above. kDeadlineExceeded when a ready bit never came (QEMU).
Status bringUp();

}  // namespace selftouch::board::clock
