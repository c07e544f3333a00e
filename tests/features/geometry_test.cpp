// Taxel geometry (geometry/taxel.hpp) against the definition in DESIGN.md §2, in double.
#include <gtest/gtest.h>

#include <set>

#include "selftouch/geometry/taxel.hpp"

namespace selftouch::geometry {
namespace {

TEST(Geometry, Dimensions) {
  EXPECT_EQ(kRows, 16);
  EXPECT_EQ(kCols, 16);
  EXPECT_EQ(kTaxels, 256);
  EXPECT_EQ(kPitchUm, 5000);
  EXPECT_EQ(kAdcMax, 4095);
  EXPECT_EQ(TaxelFrame{}.size(), 256u);
}

TEST(Geometry, IndexIsRowMajorAndBijective) {
  std::set<int> seen;
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < kCols; ++c) {
      const int i = taxelIndex(r, c);
      EXPECT_EQ(i, r * 16 + c);
      EXPECT_GE(i, 0);
      EXPECT_LT(i, kTaxels);
      seen.insert(i);
    }
  }
  EXPECT_EQ(seen.size(), 256u);
}

TEST(Geometry, CentresMatchDoubleDefinition) {
  for (int k = 0; k < 16; ++k) {
    const double expected_um = (k - 7.5) * 5000.0;
    EXPECT_EQ(static_cast<double>(taxelCentreXUm(k)), expected_um) << k;
    EXPECT_EQ(static_cast<double>(taxelCentreYUm(k)), expected_um) << k;
  }
}

TEST(Geometry, CentresAreSymmetricAndEvenlySpaced) {
  for (int k = 0; k < 16; ++k) {
    EXPECT_EQ(taxelCentreXUm(k), -taxelCentreXUm(15 - k));
    EXPECT_EQ(taxelCentreYUm(k), -taxelCentreYUm(15 - k));
    if (k > 0) {
      EXPECT_EQ(taxelCentreXUm(k) - taxelCentreXUm(k - 1), kPitchUm);
    }
  }
  // The array's geometric centre lies between the four middle taxels.
  EXPECT_EQ(taxelCentreXUm(7) + taxelCentreXUm(8), 0);
}

TEST(Geometry, PaperIndexConversion) {
  EXPECT_EQ(fromPaperIndex(1), 0);
  EXPECT_EQ(fromPaperIndex(16), 15);
  EXPECT_EQ(fromPaperIndex(8), 7);
  for (int k = 0; k < 16; ++k) EXPECT_EQ(fromPaperIndex(toPaperIndex(k)), k);
  // The paper's centre (8,8) is 0-based (7,7) at (−2.5 mm, −2.5 mm).
  EXPECT_EQ(taxelCentreXUm(fromPaperIndex(8)), -2500);
  EXPECT_EQ(taxelCentreYUm(fromPaperIndex(8)), -2500);
}

}  // namespace
}  // namespace selftouch::geometry
