// FIL: frames from the simulator through the real fw::Device; assertions on what the host decodes.
#include <gtest/gtest.h>

#include <cmath>

#include "fil_fixture.hpp"
#include "selftouch/fwsim/replay.hpp"
#include "selftouch/fwsim/sweep.hpp"

namespace selftouch::fil {
namespace {

using fwsim::FilRig;
using fwsim::Probe;

TEST(FilSweep, SubTaxelCorrectionBeatsThePapersCentroid) {
  FilRig rig(calibratedConfig());
  rig.sensor().reseedNoise(4242);  // another noise stream than the calibration's
  fwsim::SweepSpec spec;
  spec.frames_per_position = 1;
  spec.step_mm = 0.2;
  const fwsim::SweepResult r = fwsim::runSweep(rig, spec);
  EXPECT_EQ(r.missing_contact, 0u);
  EXPECT_EQ(r.stream_gaps, 0u);
  // The simulator stands for the paper's sensor: plain Eq. 1 across a taxel ≈ 0.5 mm (Fig. 2).
  EXPECT_GT(r.taxel_naive_mm.rms(), 0.4);
  EXPECT_LT(r.taxel_naive_mm.rms(), 0.65);
  // The firmware's calibrated correction: the bar is 0.3 mm RMS over all sweeps.
  EXPECT_LT(r.cop_mm.rms(), 0.15);
  EXPECT_LT(r.taxel_cop_mm.rms(), 0.15);
  EXPECT_LT(r.cop_mm.max, 0.6);
  EXPECT_LT(r.cop_mm.rms(), 0.3 * r.naive_mm.rms());
}

TEST(FilSweep, ForceIsMonotonicAndLinearAfterCalibration) {
  FilRig rig(calibratedConfig());
  fwsim::SweepSpec spec;
  spec.whole_array = false;
  const fwsim::SweepResult r = fwsim::runSweep(rig, spec);
  EXPECT_TRUE(r.force_monotonic);
  EXPECT_GT(r.force_linearity_r2, 0.995);
  // Without the calibration (identity LUT) the saturating foam makes it clearly less linear.
  fwsim::FilRigConfig raw_cfg;
  FilRig raw(raw_cfg);
  const fwsim::SweepResult u = fwsim::runSweep(raw, spec);
  EXPECT_LT(u.force_linearity_r2, r.force_linearity_r2);
}

TEST(FilPipeline, NoiseOnlyFramesNeverShowContact) {
  FilRig rig(calibratedConfig());
  settle(rig);
  for (int i = 0; i < 4000; ++i) {
    rig.stepNoContact();
    ASSERT_TRUE(rig.host().features.has_value());
    ASSERT_FALSE(rig.host().features->hasContact()) << "frame " << i;
  }
}

TEST(FilPipeline, TareRemovesAnOffsetShift) {
  fwsim::FilRigConfig c = calibratedConfig();
  c.sensor.drift_counts_per_s = 400.0;  // a fast thermal drift: 200 counts in 0.5 s
  c.device.baseline.max_slew_q16 = 0;   // drift tracking off: only a tare can follow it
  FilRig rig(c);
  settle(rig);
  for (int i = 0; i < 950; ++i) rig.stepNoContact();
  EXPECT_TRUE(rig.host().features->hasContact());  // the drift now reads as pressure
  wire::Command tare;
  tare.opcode = wire::Opcode::kTare;
  rig.sendUsbCommand(tare);
  ASSERT_FALSE(rig.host().replies.empty());
  EXPECT_TRUE(rig.host().replies.back().isAck());
  for (int i = 0; i < 40; ++i) rig.stepNoContact();
  EXPECT_FALSE(rig.host().features->hasContact());
}

TEST(FilPipeline, TwoProbesGiveTwoRegionsAndTrackTheStrongest) {
  FilRig rig(calibratedConfig());
  settle(rig);
  const Probe probes[2] = {{centreMm(3), centreMm(3), 0.8, 1.0},
                           {centreMm(11) + 1.0, centreMm(10), 2.0, 1.0}};
  for (int i = 0; i < 4; ++i) rig.step(probes);
  const auto& f = *rig.host().features;
  EXPECT_EQ(f.region_count, 2);
  EXPECT_TRUE(f.flags & features::kFlagMultiple);
  EXPECT_NEAR(f.cop_x_um / 1000.0, probes[1].x_mm, 0.3);
  EXPECT_NEAR(f.cop_y_um / 1000.0, probes[1].y_mm, 0.3);
  ASSERT_TRUE(rig.host().can_features.has_value());
  EXPECT_EQ(rig.host().can_features->region_count, 2);
}

TEST(FilPipeline, EdgeAndSaturationFlags) {
  FilRig rig(calibratedConfig());
  settle(rig);
  const Probe edge{centreMm(0) + 0.3, centreMm(8), 1.0, 1.0};
  for (int i = 0; i < 4; ++i) rig.step(edge);
  EXPECT_TRUE(rig.host().features->flags & features::kFlagEdge);
  EXPECT_FALSE(rig.host().features->flags & features::kFlagSaturated);
  const Probe centre{centreMm(8), centreMm(8), 1.0, 1.0};
  for (int i = 0; i < 4; ++i) rig.step(centre);
  EXPECT_FALSE(rig.host().features->flags & features::kFlagEdge);
  const Probe hard{centreMm(8), centreMm(8), 60.0, 1.0};
  for (int i = 0; i < 4; ++i) rig.step(hard);
  EXPECT_TRUE(rig.host().features->flags & features::kFlagSaturated);
  EXPECT_EQ(rig.host().features->peak, geometry::kAdcMax);
}

TEST(FilPipeline, StuckAndDeadTaxelsAreReportedInTheStatus) {
  fwsim::FilRigConfig c = calibratedConfig();
  FilRig rig(c);
  geometry::TaxelFrame raw;
  for (int i = 0; i < 2 * 1900 + 10; ++i) {
    rig.sensor().render({}, rig.timeS(), raw);
    raw[static_cast<std::size_t>(geometry::taxelIndex(4, 9))] = 4095;   // inverted: reads 0 → dead (open)
    raw[static_cast<std::size_t>(geometry::taxelIndex(12, 2))] = 2000;  // frozen → stuck
    rig.stepRaw(raw);
  }
  ASSERT_TRUE(rig.host().status.has_value());
  const auto& s = *rig.host().status;
  EXPECT_EQ(s.dead_taxels, 1);
  EXPECT_EQ(s.stuck_taxels, 1);
  const int d = geometry::taxelIndex(4, 9), k = geometry::taxelIndex(12, 2);
  EXPECT_TRUE(s.fault_map[static_cast<std::size_t>(d / 8)] & (1u << (d % 8)));
  EXPECT_TRUE(s.fault_map[static_cast<std::size_t>(k / 8)] & (1u << (k % 8)));
  int bits = 0;
  for (const auto b : s.fault_map) bits += __builtin_popcount(b);
  EXPECT_EQ(bits, 2);
}

TEST(FilPipeline, ReplayedRecordingGivesTheSameFeatures) {
  const std::string path = ::testing::TempDir() + "/fil_replay.strf";
  std::vector<features::ContactFeatures> live;
  {
    FilRig rig(calibratedConfig());
    fwsim::ReplayWriter w(path, 526);
    geometry::TaxelFrame raw;
    for (int i = 0; i < 300; ++i) {
      const Probe p{centreMm(6) + 0.01 * i, centreMm(9), i < 64 ? 0.0 : 1.2, 1.0};
      rig.sensor().render(std::span<const Probe>(&p, 1), rig.timeS(), raw);
      w.write(raw, rig.timeUs());
      rig.stepRaw(raw);
      live.push_back(*rig.host().features);
    }
    w.close();
  }
  FilRig replay(calibratedConfig());
  fwsim::ReplayReader r(path);
  geometry::TaxelFrame raw;
  std::uint64_t ts;
  std::size_t n = 0;
  while (r.next(raw, ts)) {
    replay.stepRaw(raw);
    ASSERT_EQ(*replay.host().features, live[n]) << n;
    ++n;
  }
  EXPECT_EQ(n, live.size());
}

}  // namespace
}  // namespace selftouch::fil
