// Re-derives the board's compile-time timing plan (timing_plan.hpp) independently: brute force over
// every legal register value with floating-point arithmetic, and checks the register layer's
// field encoding.
#include "selftouch/board/timing_plan.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "selftouch/board/reg.hpp"

namespace plan = selftouch::board::plan;
namespace reg = selftouch::board::reg;

TEST(ClockTree, MatchesTheDesignFrequencies) {
  const auto& c = plan::kClock;
  EXPECT_EQ(c.pll_m, 8u);
  EXPECT_EQ(c.pll_n, 336u);
  EXPECT_EQ(c.pll_p, 2u);
  EXPECT_EQ(c.pll_q, 7u);
  // Independent arithmetic in double.
  const double vco = 8e6 / c.pll_m * c.pll_n;
  EXPECT_DOUBLE_EQ(vco / c.pll_p, 168e6);
  EXPECT_DOUBLE_EQ(vco / c.pll_q, 48e6);
  EXPECT_DOUBLE_EQ(168e6 / c.apb1_div, 42e6);
  EXPECT_DOUBLE_EQ(168e6 / c.apb2_div, 84e6);
  EXPECT_EQ(c.apb1TimerHz(), 84'000'000u);
  EXPECT_EQ(plan::flashWaitStates(168'000'000), 5u);
  EXPECT_EQ(plan::flashWaitStates(30'000'000), 0u);
  EXPECT_EQ(plan::flashWaitStates(30'000'001), 1u);
}

TEST(ClockTree, RejectsIllegalDividers) {
  plan::ClockTree t = plan::kClock;
  t.pll_m = 16;  // VCO input 0.5 MHz
  EXPECT_FALSE(t.valid());
  t = plan::kClock;
  t.pll_p = 3;
  EXPECT_FALSE(t.valid());
  t = plan::kClock;
  t.apb1_div = 2;  // APB1 84 MHz > 42
  EXPECT_FALSE(t.valid());
  // A crystal with no exact 168/48 MHz solution is reported as such.
  EXPECT_EQ(plan::findClockTree(8'000'000, 170'000'000, 1, 4, 2).pll_m, 0u);
  // 25 MHz crystals (common on other boards) have one.
  const auto t25 = plan::findClockTree(25'000'000, 168'000'000, 1, 4, 2);
  EXPECT_TRUE(t25.valid());
  EXPECT_EQ(t25.sysclkHz(), 168'000'000u);
  EXPECT_EQ(t25.pll48Hz(), 48'000'000u);
}

TEST(CanBitTiming, OneMegabitFromApb1) {
  const auto& t = plan::kCan;
  // Brute force over every BRP/TS1/TS2: the best sample point within 75..87.5 % at exactly 1 Mbit/s.
  double best_sp = -1;
  for (int brp = 1; brp <= 1024; ++brp) {
    for (int ts1 = 1; ts1 <= 16; ++ts1) {
      for (int ts2 = 1; ts2 <= 8; ++ts2) {
        const int quanta = 1 + ts1 + ts2;
        if (quanta < 8) continue;
        if (std::fabs(42e6 / (brp * quanta) - 1e6) > 1e-6) continue;
        const double sp = double(1 + ts1) / quanta;
        if (sp < 0.75 - 1e-9 || sp > 0.875 + 1e-9) continue;
        if (std::fabs(sp - 0.875) < std::fabs(best_sp - 0.875)) best_sp = sp;
      }
    }
  }
  EXPECT_NEAR(double(1 + t.bs1) / t.quantaPerBit(), best_sp, 1e-12);
  EXPECT_EQ(t.prescaler, 3u);
  EXPECT_EQ(t.bs1, 11u);
  EXPECT_EQ(t.bs2, 2u);
  EXPECT_EQ(t.sjw, 2u);
  EXPECT_EQ(t.samplePointPermille(), 857u);  // 12 / 14
  EXPECT_EQ(t.bitrate(42'000'000), 1'000'000u);
  // CAN_BTR: SJW-1 at [25:24], TS2-1 at [22:20], TS1-1 at [19:16], BRP-1 at [9:0].
  EXPECT_EQ(t.btr(), (1u << 24) | (1u << 20) | (10u << 16) | 2u);
  // 500 kbit/s is reachable too; 4 Mbit/s is not (42 MHz / 4 MHz is not an integer number of quanta).
  EXPECT_EQ(plan::findCanBitTiming(42'000'000, 500'000, 750, 875, 875).bitrate(42'000'000), 500'000u);
  EXPECT_EQ(plan::findCanBitTiming(42'000'000, 4'000'000, 750, 875, 875).prescaler, 0u);
}

TEST(ScanBudget, OneFrameFitsIn526Microseconds) {
  const auto& b = plan::kScan;
  EXPECT_EQ(b.adc_hz, 21'000'000u);                          // APB2 84 MHz / 4 (≤ 36 MHz)
  EXPECT_EQ(plan::kAdcSampleCycles[b.sample_code], 15u);     // the longest that fits
  const double conversion_s = (15.0 + 12.0) / 21e6;          // 1.2857 µs
  const double frame_s = 16 * (8e-6 + 17 * conversion_s);    // 16 rows × (settle + 1 + 16)
  EXPECT_NEAR(b.frameNs() * 1e-9, frame_s, 16 * 17 * 1e-9);  // ns rounding per conversion
  EXPECT_LE(frame_s, 526e-6);
  // The next longer sample time (28 cycles) would not fit: 16 × (8 + 17 × 40/21) µs = 646 µs.
  EXPECT_GT(16 * (8e-6 + 17 * (28.0 + 12.0) / 21e6), 526e-6);
  EXPECT_EQ(b.conversionsPerFrame(), 256u);
  // A frame rate no sample time can reach is reported.
  EXPECT_EQ(plan::findScanBudget(84'000'000, 200'000, 8'000, 1).sample_code, 8u);
  // Trigger timer: 84 MHz, 16 rows per 526 µs → 2761 ticks per row, 8 µs settle = 672 ticks.
  EXPECT_EQ(plan::kRowPeriodTicks, 2761u);
  EXPECT_EQ(plan::kRowSettleTicks, 672u);
  EXPECT_EQ(plan::kUsTimerPrescaler, 84u);
}

TEST(Register, FieldEncoding) {
  using R = reg::Reg<0x4000'0000u>;
  using F = reg::Field<R, 4, 3>;
  static_assert(F::kMask == 0x70u);
  static_assert(F::value<5>() == 0x50u);
  EXPECT_EQ(F::make(0xffu), 0x70u);  // masked, never spills into neighbours
  EXPECT_EQ(F::extract(0xdeadbeefu), (0xdeadbeefu >> 4) & 7u);
  static_assert(reg::adc1::SqLength::kMask == 0xfu << 20);
  static_assert(reg::adc1::Extsel::value<7>() == 7u << 24);  // TIM3_CC1
  static_assert(reg::Tim3::Mms::kMask == 0x70u);
  EXPECT_EQ(reg::gpio(2), 0x4002'0800u);  // GPIOC
  EXPECT_EQ(reg::scb::kAircrReset, 0x05fa'0004u);
}
