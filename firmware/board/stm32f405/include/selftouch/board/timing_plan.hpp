// Compile-time timing plan of the STM32F405 board (pure constexpr, host tests include it too):
//  - the clock tree: HSE 8 MHz → PLL → SYSCLK 168, AHB 168, APB1 42, APB2 84, PLL48CK 48 MHz;
//  - bxCAN bit timing for 1 Mbit/s from APB1 (prescaler, BS1, BS2, SJW, sample point);
//  - the ADC scan budget: 16 rows × 16 columns per frame at 1.9 kHz within 526 µs.
// Each is derived from the RM0090 limits by a constexpr search and then static_assert'ed, so a
// change of crystal, bitrate or frame rate that no longer fits fails the build, not the board.
#pragma once

#include <cstdint>

namespace selftouch::board::plan {

// ================================ clock tree (RM0090 §6.3.2) ===================================
struct ClockTree {
  std::uint32_t hse_hz = 0;
  std::uint32_t pll_m = 0, pll_n = 0, pll_p = 0, pll_q = 0;
  std::uint32_t ahb_div = 1, apb1_div = 1, apb2_div = 1;

  constexpr std::uint32_t vcoInHz() const { return hse_hz / pll_m; }
  constexpr std::uint32_t vcoHz() const { return vcoInHz() * pll_n; }
  constexpr std::uint32_t sysclkHz() const { return vcoHz() / pll_p; }
  constexpr std::uint32_t pll48Hz() const { return vcoHz() / pll_q; }
  constexpr std::uint32_t ahbHz() const { return sysclkHz() / ahb_div; }
  constexpr std::uint32_t apb1Hz() const { return ahbHz() / apb1_div; }
  constexpr std::uint32_t apb2Hz() const { return ahbHz() / apb2_div; }
  /// Timer kernels run at 2× the APB clock when the APB prescaler is not 1 (RM0090 §6.2).
  constexpr std::uint32_t apb1TimerHz() const { return apb1_div == 1 ? apb1Hz() : 2 * apb1Hz(); }
  constexpr std::uint32_t apb2TimerHz() const { return apb2_div == 1 ? apb2Hz() : 2 * apb2Hz(); }
  /// RM0090 limits: M 2..63, N 50..432, P ∈ {2,4,6,8}, Q 2..15, VCO input 1..2 MHz, VCO 100..432 MHz,
  /// SYSCLK ≤ 168, APB1 ≤ 42, APB2 ≤ 84 MHz; exact divisions (no rounding anywhere).
  constexpr bool valid() const {
    if (pll_m < 2 || pll_m > 63 || pll_n < 50 || pll_n > 432 || pll_q < 2 || pll_q > 15) return false;
    if (pll_p != 2 && pll_p != 4 && pll_p != 6 && pll_p != 8) return false;
    if (hse_hz % pll_m != 0 || vcoHz() % pll_p != 0 || vcoHz() % pll_q != 0) return false;
    if (vcoInHz() < 1'000'000 || vcoInHz() > 2'000'000) return false;
    if (vcoHz() < 100'000'000 || vcoHz() > 432'000'000) return false;
    return sysclkHz() <= 168'000'000 && apb1Hz() <= 42'000'000 && apb2Hz() <= 84'000'000;
  }
};

/// Searches M, N, P, Q for an exact SYSCLK and an exact 48 MHz PLL48CK; prefers the largest M
/// (1 MHz VCO input, the value ST's reference clock configuration uses). pll_m == 0: none exists.
constexpr ClockTree findClockTree(std::uint32_t hse_hz, std::uint32_t sysclk_hz, std::uint32_t ahb_div,
                                  std::uint32_t apb1_div, std::uint32_t apb2_div) {
  for (std::uint32_t m = 63; m >= 2; --m) {
    if (hse_hz % m != 0) continue;
    const std::uint32_t vco_in = hse_hz / m;
    for (std::uint32_t p = 2; p <= 8; p += 2) {
      const std::uint64_t vco = std::uint64_t{sysclk_hz} * p;  // N and Q follow from VCO exactly
      if (vco % vco_in != 0 || vco % 48'000'000u != 0) continue;
      const ClockTree t{hse_hz,
                        m,
                        static_cast<std::uint32_t>(vco / vco_in),
                        p,
                        static_cast<std::uint32_t>(vco / 48'000'000u),
                        ahb_div,
                        apb1_div,
                        apb2_div};
      if (t.valid()) return t;
    }
  }
  return ClockTree{};
}

inline constexpr ClockTree kClock = findClockTree(8'000'000, 168'000'000, 1, 4, 2);
static_assert(kClock.pll_m != 0, "no PLL setting gives 168 MHz and 48 MHz from the crystal");
static_assert(kClock.valid());
static_assert(kClock.sysclkHz() == 168'000'000 && kClock.ahbHz() == 168'000'000);
static_assert(kClock.apb1Hz() == 42'000'000 && kClock.apb2Hz() == 84'000'000);
static_assert(kClock.pll48Hz() == 48'000'000, "USB OTG FS needs exactly 48 MHz");
static_assert(kClock.apb1TimerHz() == 84'000'000 && kClock.apb2TimerHz() == 168'000'000);

/// Flash wait states for 2.7–3.6 V (RM0090 Table 10: one per started 30 MHz of HCLK).
constexpr std::uint32_t flashWaitStates(std::uint32_t hclk_hz) { return (hclk_hz - 1) / 30'000'000; }
static_assert(flashWaitStates(kClock.ahbHz()) == 5);

// ================================ bxCAN bit timing (RM0090 §32.7.7) ============================
struct CanBitTiming {
  std::uint32_t prescaler = 0;  // BRP + 1, 1..1024
  std::uint32_t bs1 = 0;        // TS1 + 1, 1..16 time quanta (propagation + phase 1)
  std::uint32_t bs2 = 0;        // TS2 + 1, 1..8 time quanta
  std::uint32_t sjw = 0;        // SJW + 1, 1..4 time quanta, ≤ BS2

  constexpr std::uint32_t quantaPerBit() const { return 1 + bs1 + bs2; }
  constexpr std::uint32_t bitrate(std::uint32_t pclk_hz) const {
    return pclk_hz / (prescaler * quantaPerBit());
  }
  /// Sample point in per mille of the bit time (after SYNC_SEG + BS1).
  constexpr std::uint32_t samplePointPermille() const { return 1000 * (1 + bs1) / quantaPerBit(); }
  /// CAN_BTR value (without the LBKM/SILM test bits).
  constexpr std::uint32_t btr() const {
    return ((sjw - 1) << 24) | ((bs2 - 1) << 20) | ((bs1 - 1) << 16) | (prescaler - 1);
  }
};

/// Exact bitrate, 8..25 quanta per bit, sample point in [lo, hi] ‰; picks the sample point
/// closest to `target` ‰ (CiA 301 recommends 875 ‰), then the most quanta. SJW = min(4, BS2).
constexpr CanBitTiming findCanBitTiming(std::uint32_t pclk_hz, std::uint32_t bitrate,
                                        std::uint32_t lo_permille, std::uint32_t hi_permille,
                                        std::uint32_t target_permille) {
  CanBitTiming best{};
  std::uint32_t best_error = 0xffffffffu;
  for (std::uint32_t presc = 1; presc <= 1024; ++presc) {
    if (pclk_hz % (presc * bitrate) != 0) continue;
    const std::uint32_t quanta = pclk_hz / (presc * bitrate);
    if (quanta < 8 || quanta > 25) continue;
    for (std::uint32_t bs2 = 1; bs2 <= 8; ++bs2) {
      const std::uint32_t bs1 = quanta - 1 - bs2;
      if (bs1 < 1 || bs1 > 16) continue;
      const CanBitTiming t{presc, bs1, bs2, bs2 < 4 ? bs2 : 4};
      const std::uint32_t sp = t.samplePointPermille();
      if (sp < lo_permille || sp > hi_permille) continue;
      const std::uint32_t error = sp > target_permille ? sp - target_permille : target_permille - sp;
      if (error < best_error || (error == best_error && quanta > best.quantaPerBit())) {
        best = t;
        best_error = error;
      }
    }
  }
  return best;
}

inline constexpr std::uint32_t kCanBitrate = 1'000'000;
inline constexpr CanBitTiming kCan = findCanBitTiming(kClock.apb1Hz(), kCanBitrate, 750, 875, 875);
static_assert(kCan.prescaler != 0, "no bxCAN timing gives 1 Mbit/s from APB1");
static_assert(kCan.bitrate(kClock.apb1Hz()) == kCanBitrate &&
              kCan.prescaler * kCan.quantaPerBit() * kCanBitrate == kClock.apb1Hz());
static_assert(kCan.bs1 >= 1 && kCan.bs1 <= 16 && kCan.bs2 >= 1 && kCan.bs2 <= 8);
static_assert(kCan.sjw >= 1 && kCan.sjw <= 4 && kCan.sjw <= kCan.bs2);
static_assert(kCan.samplePointPermille() >= 750 && kCan.samplePointPermille() <= 875);

// ================================ ADC scan budget (RM0090 §13, DS8626 §5.3.20) ===================
/// Sample-time settings of SMPRx (ADC clock cycles), index = register code.
inline constexpr std::uint32_t kAdcSampleCycles[8] = {3, 15, 28, 56, 84, 112, 144, 480};
inline constexpr std::uint32_t kAdcConversionCycles12Bit = 12;  // successive approximation, 12 bit

struct ScanBudget {
  std::uint32_t adc_hz = 0;               // ADCCLK = APB2 / prescaler
  std::uint32_t adc_prescaler = 0;        // 2, 4, 6 or 8
  std::uint32_t sample_code = 0;          // SMPRx code (index into kAdcSampleCycles)
  std::uint32_t rows = 16, columns = 16;  // the matrix
  std::uint32_t discard_per_row = 0;      // conversions thrown away per row after settling
  std::uint32_t row_settle_ns = 0;        // row drive → first sample
  std::uint32_t frame_period_ns = 0;      // 1 / frame rate

  constexpr std::uint32_t cyclesPerConversion() const {
    return kAdcSampleCycles[sample_code] + kAdcConversionCycles12Bit;
  }
  /// Nanoseconds per conversion, rounded up (budget side).
  constexpr std::uint32_t conversionNs() const {
    return static_cast<std::uint32_t>((std::uint64_t{cyclesPerConversion()} * 1'000'000'000u + adc_hz - 1) /
                                      adc_hz);
  }
  constexpr std::uint32_t conversionsPerFrame() const { return rows * columns; }
  constexpr std::uint32_t rowNs() const {
    return row_settle_ns + (columns + discard_per_row) * conversionNs();
  }
  constexpr std::uint32_t frameNs() const { return rows * rowNs(); }
  constexpr bool fits() const { return adc_hz <= 36'000'000 && frameNs() <= frame_period_ns; }
};

/// The longest sample time (best accuracy on the matrix' source impedance) at the fastest legal
/// ADC clock whose frame still fits the period. sample_code == 8 when nothing fits.
constexpr ScanBudget findScanBudget(std::uint32_t apb2_hz, std::uint32_t frame_period_ns,
                                    std::uint32_t row_settle_ns, std::uint32_t discard_per_row) {
  for (std::uint32_t presc = 2; presc <= 8; presc += 2) {
    if (apb2_hz / presc > 36'000'000) continue;  // ADCCLK ≤ 36 MHz at 2.4–3.6 V
    for (std::uint32_t code = 8; code-- > 0;) {
      const ScanBudget b{apb2_hz / presc, presc,         code,           16, 16,
                         discard_per_row, row_settle_ns, frame_period_ns};
      if (b.fits()) return b;
    }
    return ScanBudget{apb2_hz / presc, presc, 8, 16, 16, discard_per_row, row_settle_ns, frame_period_ns};
  }
  return ScanBudget{};
}

inline constexpr std::uint32_t kFramePeriodNs = 526'000;  // 1.9 kHz (DESIGN.md §4)
inline constexpr std::uint32_t kRowSettleNs = 8'000;      // hal::ScanTiming::row_settle_us default
inline constexpr std::uint32_t kDiscardPerRow = 1;        // hal::ScanTiming::discard_conversions default
inline constexpr ScanBudget kScan =
    findScanBudget(kClock.apb2Hz(), kFramePeriodNs, kRowSettleNs, kDiscardPerRow);
static_assert(kScan.sample_code < 8, "no ADC sample time fits 256 conversions into one frame");
static_assert(kScan.adc_hz == 21'000'000 && kScan.adc_prescaler == 4);
static_assert(kScan.conversionsPerFrame() == 256);
static_assert(kScan.fits() && kScan.frameNs() <= 526'000, "one frame must fit in 526 µs");

/// Row period of the trigger timer (TIM3 on APB1, timer clock 84 MHz) in timer ticks, and the
/// compare offset at which the row's conversions start (the settling time).
inline constexpr std::uint32_t kScanTimerHz = kClock.apb1TimerHz();
inline constexpr std::uint32_t kRowPeriodTicks = static_cast<std::uint32_t>(
    std::uint64_t{kFramePeriodNs} * (kScanTimerHz / 1'000'000) / 1000 / kScan.rows);
inline constexpr std::uint32_t kRowSettleTicks =
    static_cast<std::uint32_t>(std::uint64_t{kRowSettleNs} * (kScanTimerHz / 1'000'000) / 1000);
static_assert(kRowPeriodTicks <= 0xffff && kRowSettleTicks < kRowPeriodTicks, "TIM3 is a 16-bit timer");
static_assert(std::uint64_t{kScan.rowNs()} * kScanTimerHz <= std::uint64_t{kRowPeriodTicks} * 1'000'000'000u,
              "a row's settling and conversions must fit in one timer period");

/// Microsecond clock: TIM2 (32-bit) at 1 MHz.
inline constexpr std::uint32_t kUsTimerPrescaler = kClock.apb1TimerHz() / 1'000'000;
static_assert(kUsTimerPrescaler * 1'000'000 == kClock.apb1TimerHz());

}  // namespace selftouch::board::plan
