// SysTick as a free-running 24-bit down-counter on the processor clock (CLKSOURCE = 1).
//
// Under QEMU with `-icount shift=0` every instruction advances virtual time by 1 ns, so at the
// board's 168 MHz one SysTick tick is 1e9 / 168e6 ≈ 5.952 instructions: the counter becomes an
// instruction counter (tools/fw-bench calibrates the ratio with a loop of known instruction count,
// calibrationLoop below). On silicon the same counter measures core clock cycles.
// DWT->CYCCNT is not usable: it reads 0 under QEMU.
#pragma once

#include <cstdint>

namespace selftouch::board::systick {

inline constexpr std::uint32_t kMask = 0x00ffffffu;
inline constexpr std::uint32_t kCsr = 0xe000e010u;
inline constexpr std::uint32_t kRvr = 0xe000e014u;
inline constexpr std::uint32_t kCvr = 0xe000e018u;

/// Starts the counter: reload 2^24 − 1, processor clock, no interrupt.
void start();

/// The current (down-counting) value. Inline so that a measurement costs a few instructions.
inline std::uint32_t now() { return *reinterpret_cast<volatile std::uint32_t*>(kCvr); }

/// Ticks elapsed from `earlier` to `later` (two now() values; valid for < 2^24 ticks).
constexpr std::uint32_t elapsed(std::uint32_t earlier, std::uint32_t later) {
  return (earlier - later) & kMask;
}

/// Executes exactly 2·iterations + kCalibrationLoopFixedInstructions instructions between its two
/// SysTick reads and returns the elapsed ticks (the loop is hand-written assembly: subs + bne).
inline constexpr std::uint32_t kCalibrationLoopFixedInstructions = 0;
std::uint32_t calibrationLoop(std::uint32_t iterations);

}  // namespace selftouch::board::systick
