#include "selftouch/fw/health.hpp"

#include <gtest/gtest.h>

namespace selftouch::fw {
namespace {

TEST(FaultDetector, FindsDeadAndStuckTaxelsPerWindow) {
  FaultDetector d;
  d.configure(64, 0);
  geometry::TaxelFrame f;
  for (int n = 0; n < 64; ++n) {
    for (int i = 0; i < 256; ++i)
      f[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(150 + (n + i) % 3);
    f[10] = 0;     // open line: dead
    f[20] = 4095;  // short: stuck at full scale
    f[30] = 777;   // frozen reading: stuck
    d.update(f);
  }
  EXPECT_EQ(d.windows(), 1u);
  EXPECT_EQ(d.dead(), 1);
  EXPECT_EQ(d.stuck(), 2);
  EXPECT_TRUE(d.faulty(10));
  EXPECT_TRUE(d.faulty(20));
  EXPECT_TRUE(d.faulty(30));
  EXPECT_FALSE(d.faulty(11));
  // Repaired in the next window.
  for (int n = 0; n < 64; ++n) {
    for (int i = 0; i < 256; ++i)
      f[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>(150 + (n + i) % 3);
    d.update(f);
  }
  EXPECT_EQ(d.dead() + d.stuck(), 0);
  EXPECT_FALSE(d.faulty(10));
}

}  // namespace
}  // namespace selftouch::fw
