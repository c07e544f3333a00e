// Feature kernel vs an independent double-precision reference (flood fill, doubles, std::vector).
//
// The reference re-implements the contract of features/kernel.hpp from its text: a breadth-first
// flood fill (not runs, not union-find) over 8-neighbours, regions numbered by their first taxel in
// row-major order, sums and centroid in double with µm taxel centres. The kernel must match
// pressure, peak, area, region count and flags exactly, and its COP must be the reference centroid
// rounded to nearest (error ≤ 0.5 µm, exact rounding checked away from ties).
#include "selftouch/features/kernel.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace selftouch::features {
namespace {

using geometry::TaxelFrame;

struct RefFeatures {
  bool contact = false;
  double pressure = 0;
  double cop_x_um = 0;
  double cop_y_um = 0;
  int peak = 0;
  int area = 0;
  int regions = 0;
  bool edge = false;
  bool saturated = false;
};

RefFeatures reference(const TaxelFrame& f, int threshold) {
  auto value = [&](int r, int c) { return std::min<int>(f[static_cast<std::size_t>(r * 16 + c)], 4095); };
  auto active = [&](int r, int c) { return value(r, c) > threshold; };
  std::vector<int> region_of(256, -1);
  struct Acc {
    double w = 0, wx = 0, wy = 0;
    int peak = 0, area = 0;
    bool edge = false;
  };
  std::vector<Acc> regions;
  for (int r0 = 0; r0 < 16; ++r0) {
    for (int c0 = 0; c0 < 16; ++c0) {
      if (!active(r0, c0) || region_of[static_cast<std::size_t>(r0 * 16 + c0)] >= 0) continue;
      const int id = static_cast<int>(regions.size());
      regions.emplace_back();
      std::vector<std::pair<int, int>> queue{{r0, c0}};
      region_of[static_cast<std::size_t>(r0 * 16 + c0)] = id;
      for (std::size_t q = 0; q < queue.size(); ++q) {
        const auto [r, c] = queue[q];
        Acc& a = regions[static_cast<std::size_t>(id)];
        const double w = value(r, c) - threshold;
        a.w += w;
        a.wx += w * (c - 7.5) * 5000.0;
        a.wy += w * (r - 7.5) * 5000.0;
        a.peak = std::max(a.peak, value(r, c));
        a.area += 1;
        a.edge = a.edge || r == 0 || r == 15 || c == 0 || c == 15;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr;
            const int cc = c + dc;
            if (rr < 0 || rr > 15 || cc < 0 || cc > 15 || !active(rr, cc)) continue;
            int& slot = region_of[static_cast<std::size_t>(rr * 16 + cc)];
            if (slot < 0) {
              slot = id;
              queue.emplace_back(rr, cc);
            }
          }
        }
      }
    }
  }
  RefFeatures out;
  out.regions = static_cast<int>(regions.size());
  if (regions.empty()) return out;
  std::size_t best = 0;
  for (std::size_t i = 1; i < regions.size(); ++i) {
    if (regions[i].w > regions[best].w) best = i;
  }
  const Acc& a = regions[best];
  out.contact = true;
  out.pressure = a.w;
  out.cop_x_um = a.wx / a.w;
  out.cop_y_um = a.wy / a.w;
  out.peak = a.peak;
  out.area = a.area;
  out.edge = a.edge;
  out.saturated = a.peak >= 4095;
  return out;
}

/// Checks one frame; returns the worst COP error in µm (0 without contact).
double checkFrame(const TaxelFrame& f, int threshold, const char* what) {
  const RefFeatures ref = reference(f, threshold);
  const ContactFeatures k = computeFeatures(f, KernelConfig{static_cast<std::uint16_t>(threshold)});
  SCOPED_TRACE(testing::Message() << what << " threshold=" << threshold);
  EXPECT_EQ(k.region_count, ref.regions);
  EXPECT_EQ(k.hasContact(), ref.contact);
  if (!ref.contact) {
    EXPECT_EQ(k, ContactFeatures{});
    return 0.0;
  }
  EXPECT_EQ(static_cast<double>(k.pressure), ref.pressure);
  EXPECT_EQ(k.peak, ref.peak);
  EXPECT_EQ(k.area, ref.area);
  EXPECT_EQ((k.flags & kFlagEdge) != 0, ref.edge);
  EXPECT_EQ((k.flags & kFlagSaturated) != 0, ref.saturated);
  EXPECT_EQ((k.flags & kFlagMultiple) != 0, ref.regions > 1);
  EXPECT_EQ(k.flags & ~(kFlagContact | kFlagEdge | kFlagSaturated | kFlagMultiple), 0);
  double worst = 0;
  for (auto [got, exact] : {std::pair{k.cop_x_um, ref.cop_x_um}, std::pair{k.cop_y_um, ref.cop_y_um}}) {
    const double err = std::abs(got - exact);
    worst = std::max(worst, err);
    EXPECT_LE(err, 0.5 + 1e-9) << "cop " << got << " vs " << exact;
    const double frac = exact - std::floor(exact);
    if (std::abs(frac - 0.5) > 1e-6) {
      EXPECT_EQ(static_cast<double>(got), std::floor(exact + 0.5)) << "not rounded to nearest";
    } else {
      EXPECT_EQ(static_cast<double>(got), std::ceil(exact)) << "tie not rounded towards +inf";
    }
  }
  // The float reference shares the labelling; its centroid is close to the exact one.
  const FloatFeatures ff = computeFeaturesFloat(f, KernelConfig{static_cast<std::uint16_t>(threshold)});
  EXPECT_EQ(ff.region_count, k.region_count);
  EXPECT_EQ(ff.flags, k.flags);
  EXPECT_EQ(ff.peak, k.peak);
  EXPECT_EQ(ff.area, k.area);
  EXPECT_EQ(static_cast<double>(ff.pressure), ref.pressure);
  EXPECT_NEAR(static_cast<double>(ff.cop_x_um), ref.cop_x_um, 0.02);
  EXPECT_NEAR(static_cast<double>(ff.cop_y_um), ref.cop_y_um, 0.02);
  return worst;
}

TaxelFrame frameFrom(const std::vector<const char*>& rows, std::uint16_t on = 1000) {
  TaxelFrame f{};
  for (std::size_t r = 0; r < rows.size(); ++r) {
    for (std::size_t c = 0; rows[r][c] != '\0'; ++c) {
      if (rows[r][c] != '.') f[r * 16 + c] = on;
    }
  }
  return f;
}

// ------------------------------------------------------------------------------- structured cases

TEST(FeatureKernel, EmptyFrame) {
  TaxelFrame f{};
  EXPECT_EQ(computeFeatures(f, {}), ContactFeatures{});
  f.fill(40);  // at the threshold: still inactive
  EXPECT_EQ(computeFeatures(f, KernelConfig{40}), ContactFeatures{});
  checkFrame(f, 40, "flat at threshold");
}

TEST(FeatureKernel, SingleTaxelEveryPosition) {
  for (int r = 0; r < 16; ++r) {
    for (int c = 0; c < 16; ++c) {
      TaxelFrame f{};
      f[static_cast<std::size_t>(r * 16 + c)] = 1040;
      const ContactFeatures k = computeFeatures(f, KernelConfig{40});
      EXPECT_EQ(k.pressure, 1000u);
      EXPECT_EQ(k.cop_x_um, geometry::taxelCentreXUm(c));
      EXPECT_EQ(k.cop_y_um, geometry::taxelCentreYUm(r));
      EXPECT_EQ(k.area, 1);
      EXPECT_EQ(k.peak, 1040);
      EXPECT_EQ(k.region_count, 1);
      const bool edge = r == 0 || r == 15 || c == 0 || c == 15;
      EXPECT_EQ(k.flags, kFlagContact | (edge ? kFlagEdge : 0));
      checkFrame(f, 40, "single taxel");
    }
  }
}

TEST(FeatureKernel, KnownCentroidBetweenTwoTaxels) {
  TaxelFrame f{};
  f[7 * 16 + 7] = 140;  // w = 100
  f[7 * 16 + 8] = 340;  // w = 300 → x = −2500 + 0.75·5000 = 1250
  const ContactFeatures k = computeFeatures(f, KernelConfig{40});
  EXPECT_EQ(k.cop_x_um, 1250);
  EXPECT_EQ(k.cop_y_um, -2500);
  EXPECT_EQ(k.pressure, 400u);
  EXPECT_EQ(k.peak, 340);
}

TEST(FeatureKernel, TwoEqualRegionsTrackTheFirst) {
  TaxelFrame f = frameFrom({"................", "..##........##..", "..##........##.."});
  const ContactFeatures k = computeFeatures(f, KernelConfig{40});
  EXPECT_EQ(k.region_count, 2);
  EXPECT_EQ(k.flags, kFlagContact | kFlagMultiple);
  EXPECT_EQ(k.cop_x_um, geometry::taxelCentreXUm(2) + 2500);  // the left one: first in row-major
  checkFrame(f, 40, "two equal");
  // Equal, but the second starts earlier in row-major order in a later row: still the first found.
  TaxelFrame g = frameFrom(
      {"..........##....", "..........##....", "................", "##..............", "##.............."});
  EXPECT_EQ(computeFeatures(g, {}).cop_x_um, geometry::taxelCentreXUm(10) + 2500);
  checkFrame(g, 40, "two equal, rows");
}

TEST(FeatureKernel, LargestRegionIsTracked) {
  TaxelFrame f = frameFrom({"#...............", "................", "..........###..."});
  f[0] = 4000;  // one taxel, w = 3960 > 3 · 960
  EXPECT_EQ(computeFeatures(f, {}).area, 1);
  f[0] = 1000;
  EXPECT_EQ(computeFeatures(f, {}).area, 3);
  checkFrame(f, 40, "largest");
}

TEST(FeatureKernel, DiagonalConnectivity) {
  TaxelFrame f = frameFrom({"#...............", ".#..............", "..#.............", "...#...........#",
                            "..............#.", ".............#.."});
  const ContactFeatures k = computeFeatures(f, {});
  EXPECT_EQ(k.region_count, 2);
  EXPECT_EQ(k.area, 4);
  checkFrame(f, 40, "diagonal");
  // Anti-diagonal joining two runs that first look separate (merge of two regions).
  TaxelFrame g = frameFrom({"#.#.#.#.#.#.#.#.", ".#.#.#.#.#.#.#.#"});
  EXPECT_EQ(computeFeatures(g, {}).region_count, 1);
  EXPECT_EQ(computeFeatures(g, {}).area, 16);
  checkFrame(g, 40, "zigzag");
}

TEST(FeatureKernel, NotConnectedAcrossAGap) {
  TaxelFrame f = frameFrom({"##.##...........", "................", "##.............."});
  EXPECT_EQ(computeFeatures(f, {}).region_count, 3);
  checkFrame(f, 40, "gaps");
}

TEST(FeatureKernel, UShapeMergesRegions) {
  TaxelFrame f = frameFrom({"...#.......#....", "...#.......#....", "...#.......#....", "...#########...."});
  const ContactFeatures k = computeFeatures(f, {});
  EXPECT_EQ(k.region_count, 1);
  EXPECT_EQ(k.area, 15);
  checkFrame(f, 40, "U");
  TaxelFrame w = frameFrom({"#...#...#...#...", "#...#...#...#...", ".#.#.#.#.#.#.#..", "..#...#...#...#."});
  EXPECT_EQ(computeFeatures(w, {}).region_count, 1);
  checkFrame(w, 40, "W");
}

TEST(FeatureKernel, RingShapedRegion) {
  TaxelFrame f = frameFrom({"................", "................", "................", "....######......",
                            "....#....#......", "....#....#......", "....#....#......", "....######......"});
  f[5 * 16 + 6] = 3000;  // an island inside the ring
  const ContactFeatures k = computeFeatures(f, {});
  EXPECT_EQ(k.region_count, 2);
  EXPECT_EQ(k.area, 18);
  EXPECT_EQ(k.cop_x_um, (geometry::taxelCentreXUm(4) + geometry::taxelCentreXUm(9)) / 2);
  EXPECT_EQ(k.cop_y_um, (geometry::taxelCentreYUm(3) + geometry::taxelCentreYUm(7)) / 2);
  checkFrame(f, 40, "ring");
}

TEST(FeatureKernel, FullFrameAndSaturation) {
  TaxelFrame f{};
  f.fill(4095);
  ContactFeatures k = computeFeatures(f, KernelConfig{0});
  EXPECT_EQ(k.pressure, 256u * 4095u);
  EXPECT_EQ(k.cop_x_um, 0);
  EXPECT_EQ(k.cop_y_um, 0);
  EXPECT_EQ(k.area, 256);
  EXPECT_EQ(k.region_count, 1);
  EXPECT_EQ(k.flags, kFlagContact | kFlagEdge | kFlagSaturated);
  checkFrame(f, 0, "full");
  f.fill(65535);  // out-of-contract values are clamped to 4095
  EXPECT_EQ(computeFeatures(f, KernelConfig{0}), k);
  checkFrame(f, 0, "full clamped");
}

TEST(FeatureKernel, SaturationOnlyCountsForTheTrackedRegion) {
  TaxelFrame f = frameFrom({"#...............", "................", ".....#####......"});
  f[0] = 4095;  // saturated, but the smaller region
  EXPECT_EQ(computeFeatures(f, {}).flags, kFlagContact | kFlagMultiple);
  checkFrame(f, 40, "saturated untracked");
}

TEST(FeatureKernel, ThresholdExtremes) {
  TaxelFrame f{};
  f.fill(4095);
  EXPECT_EQ(computeFeatures(f, KernelConfig{4095}), ContactFeatures{});
  EXPECT_EQ(computeFeatures(f, KernelConfig{65535}), ContactFeatures{});
  checkFrame(f, 4095, "thr 4095");
  const ContactFeatures k = computeFeatures(f, KernelConfig{4094});
  EXPECT_EQ(k.pressure, 256u);
  checkFrame(f, 4094, "thr 4094");
}

TEST(FeatureKernel, MaximumRegionCount) {
  TaxelFrame f{};
  for (int r = 0; r < 16; r += 2)
    for (int c = 0; c < 16; c += 2)
      f[static_cast<std::size_t>(r * 16 + c)] = static_cast<std::uint16_t>(100 + r * 16 + c);
  const ContactFeatures k = computeFeatures(f, {});
  EXPECT_EQ(k.region_count, 64);
  EXPECT_EQ(k.area, 1);
  EXPECT_EQ(k.cop_x_um, geometry::taxelCentreXUm(14));
  EXPECT_EQ(k.cop_y_um, geometry::taxelCentreYUm(14));
  checkFrame(f, 40, "64 regions");
  // Checkerboard: all one region through diagonals, with the maximum number of runs (128).
  TaxelFrame g{};
  for (int i = 0; i < 256; ++i) g[static_cast<std::size_t>(i)] = ((i / 16 + i % 16) % 2) ? 900 : 0;
  EXPECT_EQ(computeFeatures(g, {}).region_count, 1);
  checkFrame(g, 40, "checkerboard");
}

TEST(FeatureKernel, CombTeethMergeLate) {
  // Every column active in alternate runs that merge only in the last row: many regions created
  // and merged (exercises union-find depth).
  TaxelFrame f = frameFrom({"#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.",
                            "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.",
                            "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.",
                            "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "#.#.#.#.#.#.#.#.", "################"});
  EXPECT_EQ(computeFeatures(f, {}).region_count, 1);
  checkFrame(f, 40, "comb");
  // Staircase merging right-to-left.
  TaxelFrame g = frameFrom({"...............#", ".............#.#", "...........#.#.#", ".........#.#.#.#",
                            ".......#.#.#.#.#", ".....#.#.#.#.#.#", "...#.#.#.#.#.#.#", ".#.#.#.#.#.#.#.#",
                            "################"});
  EXPECT_EQ(computeFeatures(g, {}).region_count, 1);
  checkFrame(g, 40, "staircase");
}

// ------------------------------------------------------------------------------- random frames

struct Generator {
  std::mt19937_64 rng;
  explicit Generator(std::uint64_t seed) : rng(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  int integer(int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); }

  void addBlob(std::vector<double>& acc, double peak) {
    const double cx = uniform(-1.0, 16.0);
    const double cy = uniform(-1.0, 16.0);
    const double sx = uniform(0.4, 3.0);
    const double sy = uniform(0.4, 3.0);
    for (int r = 0; r < 16; ++r)
      for (int c = 0; c < 16; ++c)
        acc[static_cast<std::size_t>(r * 16 + c)] +=
            peak * std::exp(-0.5 * ((c - cx) * (c - cx) / (sx * sx) + (r - cy) * (r - cy) / (sy * sy)));
  }

  TaxelFrame frame() {
    std::vector<double> acc(256, 0.0);
    const int kind = integer(0, 5);
    const int blobs = kind == 0 ? 0 : (kind <= 2 ? 1 : integer(2, 5));
    for (int b = 0; b < blobs; ++b) addBlob(acc, uniform(50.0, kind == 5 ? 9000.0 : 3500.0));
    const double noise = uniform(0.0, integer(0, 3) == 0 ? 80.0 : 15.0);
    const double salt = integer(0, 3) == 0 ? uniform(0.0, 0.2) : 0.0;
    TaxelFrame f{};
    for (std::size_t i = 0; i < 256; ++i) {
      double v = acc[i] + noise * std::normal_distribution<double>(0.0, 1.0)(rng);
      if (uniform(0.0, 1.0) < salt) v += uniform(0.0, 4095.0);
      if (v < 0) v = 0;
      const double cap = integer(0, 50) == 0 ? 65535.0 : 4095.0;  // rarely: out-of-contract values
      f[i] = static_cast<std::uint16_t>(std::min(std::round(v), cap));
    }
    return f;
  }
};

TEST(FeatureKernel, RandomFramesMatchReference) {
  Generator gen(0x5e1f70c4);
  double worst = 0;
  int with_contact = 0;
  int multiple = 0;
  int saturated = 0;
  int edge = 0;
  for (int i = 0; i < 4000; ++i) {
    const TaxelFrame f = gen.frame();
    const int threshold = gen.integer(0, 20) == 0 ? gen.integer(0, 4100) : gen.integer(20, 120);
    worst = std::max(worst, checkFrame(f, threshold, "random"));
    const ContactFeatures k = computeFeatures(f, KernelConfig{static_cast<std::uint16_t>(threshold)});
    with_contact += k.hasContact();
    multiple += (k.flags & kFlagMultiple) != 0;
    saturated += (k.flags & kFlagSaturated) != 0;
    edge += (k.flags & kFlagEdge) != 0;
    if (HasFailure()) {
      ADD_FAILURE() << "first failing random frame: " << i;
      break;
    }
  }
  // The generator must actually exercise every case.
  EXPECT_GT(with_contact, 2000);
  EXPECT_GT(multiple, 300);
  EXPECT_GT(saturated, 100);
  EXPECT_GT(edge, 300);
  EXPECT_LE(worst, 0.5 + 1e-9);
  RecordProperty("worst_cop_error_um", std::to_string(worst));
}

TEST(FeatureKernel, SubTaxelSweepIsExactlyRounded) {
  // Two taxels with complementary weights sweep the COP across a pitch in 1-count steps.
  for (int w = 0; w <= 2000; ++w) {
    TaxelFrame f{};
    f[5 * 16 + 3] = static_cast<std::uint16_t>(40 + 1 + w);
    f[5 * 16 + 4] = static_cast<std::uint16_t>(40 + 1 + (2000 - w));
    checkFrame(f, 40, "sweep");
  }
}

}  // namespace
}  // namespace selftouch::features
