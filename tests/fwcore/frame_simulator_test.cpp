#include "selftouch/fwsim/frame_simulator.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

namespace selftouch::fwsim {
namespace {

TEST(FrameSimulator, DeterministicForASeed) {
  FrameSimulator a, b;
  const Probe p{1.3, -2.2, 1.0, 1.0};
  geometry::TaxelFrame fa, fb;
  for (int n = 0; n < 5; ++n) {
    a.render(std::span<const Probe>(&p, 1), n * 1e-3, fa);
    b.render(std::span<const Probe>(&p, 1), n * 1e-3, fb);
    EXPECT_EQ(fa, fb);
  }
  SensorParams other;
  other.seed = 2;
  FrameSimulator c(other);
  c.render(std::span<const Probe>(&p, 1), 0.0, fb);
  a.reseedNoise(1);
  a.render(std::span<const Probe>(&p, 1), 0.0, fa);
  EXPECT_NE(fa, fb);
}

TEST(FrameSimulator, PressureIntegratesTheForceOverTheElectrodes) {
  SensorParams sp;
  FrameSimulator s(sp);
  TaxelValues p{};
  s.addPressureKpa(Probe{0.0, 0.0, 2.0, 1.0}, p);  // centre of the array, between four taxels
  double force_n = 0;
  for (const double v : p) force_n += v * sp.electrode_mm * sp.electrode_mm / 1000.0;  // kPa·mm² → N
  // The load on the gaps between electrodes is lost: less than the applied force, but most of it.
  EXPECT_LT(force_n, 2.0);
  EXPECT_GT(force_n, 2.0 * 0.45);
  // Symmetric about the four central taxels.
  EXPECT_NEAR(p[static_cast<std::size_t>(geometry::taxelIndex(7, 7))],
              p[static_cast<std::size_t>(geometry::taxelIndex(8, 8))], 1e-9);
  EXPECT_NEAR(p[static_cast<std::size_t>(geometry::taxelIndex(7, 8))],
              p[static_cast<std::size_t>(geometry::taxelIndex(8, 7))], 1e-9);
}

TEST(FrameSimulator, NoiseHasTheConfiguredSigmaAndPolarityIsInverted) {
  SensorParams sp;
  sp.drift_counts_per_s = 0;
  FrameSimulator s(sp);
  geometry::TaxelFrame f;
  double sum = 0, sum2 = 0;
  const int n = 4000;
  for (int k = 0; k < n; ++k) {
    s.render({}, 0.0, f);
    const double v = 4095.0 - f[37];  // inverted wiring
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / n;
  const double sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, s.offset(37), 0.3);
  EXPECT_NEAR(sd, sp.noise_counts, 0.25);  // includes quantisation (1/12 count²)
}

TEST(FrameSimulator, SaturatesAtTheAdcRailAndGhostsAlongRowsAndColumns) {
  SensorParams sp;
  sp.noise_counts = 0;
  sp.gain_spread = 0;
  sp.inverted = false;
  FrameSimulator s(sp);
  geometry::TaxelFrame f;
  const Probe hard{geometry::taxelCentreXUm(5) / 1000.0, geometry::taxelCentreYUm(5) / 1000.0, 200.0, 1.0};
  s.render(std::span<const Probe>(&hard, 1), 0.0, f);
  EXPECT_EQ(f[static_cast<std::size_t>(geometry::taxelIndex(5, 5))], 4095);
  // Crosstalk: a taxel far away but in the same row reads more than one in neither row nor column.
  SensorParams nx = sp;
  const Probe p{geometry::taxelCentreXUm(5) / 1000.0, geometry::taxelCentreYUm(5) / 1000.0, 1.0, 1.0};
  FrameSimulator s1(nx);
  s1.render(std::span<const Probe>(&p, 1), 0.0, f);
  const double same_row =
      f[static_cast<std::size_t>(geometry::taxelIndex(5, 14))] - s1.offset(geometry::taxelIndex(5, 14));
  const double same_col =
      f[static_cast<std::size_t>(geometry::taxelIndex(14, 5))] - s1.offset(geometry::taxelIndex(14, 5));
  const double neither =
      f[static_cast<std::size_t>(geometry::taxelIndex(14, 14))] - s1.offset(geometry::taxelIndex(14, 14));
  EXPECT_GT(same_row, neither + 2.0);
  EXPECT_GT(same_col, neither + 2.0);
  nx.crosstalk_row = nx.crosstalk_col = 0;
  FrameSimulator s2(nx);
  s2.render(std::span<const Probe>(&p, 1), 0.0, f);
  EXPECT_NEAR(
      f[static_cast<std::size_t>(geometry::taxelIndex(5, 14))] - s2.offset(geometry::taxelIndex(5, 14)), 0.0,
      0.51);
}

TEST(FrameSimulator, ResponseIsMonotonicAndSaturating) {
  FrameSimulator s;
  double prev = -1;
  for (double p = 0; p < 2000; p += 25) {
    const double r = s.response(p);
    EXPECT_GT(r, prev);
    prev = r;
  }
  EXPECT_LT(s.response(1e6), s.params().span_counts);
  EXPECT_NEAR(s.response(s.params().p_half_kpa), s.params().span_counts / 2, 1e-9);
}

// The defaults stand for the paper's sensor: the plain Eq. 1 centroid of the noise-free pressure
// (no threshold, no calibration) across taxel (7,7) at 1 N has about the paper's 0.5 mm error.
TEST(FrameSimulator, DefaultsReproduceThePapersCentroidError) {
  FrameSimulator s;
  double se = 0;
  int n = 0;
  const double xc = geometry::taxelCentreXUm(7) / 1000.0, yc = geometry::taxelCentreYUm(7) / 1000.0;
  for (int i = 0; i <= 50; ++i) {
    const double x = xc - 2.5 + 5.0 * i / 50;
    TaxelValues p{};
    s.addPressureKpa(Probe{x, yc, 1.0, 1.0}, p);
    double w = 0, wx = 0;
    for (int k = 0; k < 256; ++k) {
      const double v = std::floor(p[static_cast<std::size_t>(k)] * 10 + 0.5);  // 0.1 kPa counts
      if (v <= 12) continue;                                                   // the default threshold
      w += v - 12;
      wx += (v - 12) * geometry::taxelCentreXUm(k % 16) / 1000.0;
    }
    se += (wx / w - x) * (wx / w - x);
    ++n;
  }
  const double rms = std::sqrt(se / n);
  EXPECT_GT(rms, 0.4);
  EXPECT_LT(rms, 0.65);
}

}  // namespace
}  // namespace selftouch::fwsim
