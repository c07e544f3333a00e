// FIL: a minute at 1.9 kHz — every feature frame arrives, in order, on USB and CAN; periodic
// status, health and time sync at ~10 Hz; back-pressure is counted, never blocks the scan.
#include <gtest/gtest.h>

#include <cmath>

#include "fil_fixture.hpp"

namespace selftouch::fil {
namespace {

using fwsim::FilRig;

// One minute of simulated time at the scan rate, a static 1 N contact held throughout: the contact
// survives drift tracking, and every feature frame arrives in order on USB and CAN with no drops.
TEST(FilStream, StaticContactHeldSixtySecondsAtScanRateNoDropsContiguousSequences) {
  FilRig rig(calibratedConfig());
  settle(rig, 1000);
  const fwsim::Probe p{centreMm(7) + 0.7, centreMm(9) - 1.1, 1.0, 1.0};
  for (int i = 0; i < 100; ++i) rig.step(p);
  const auto start = *rig.host().features;
  ASSERT_TRUE(start.hasContact());
  const auto& h = rig.host();
  const auto feat0 = h.streams[wire::streamIndex(wire::Stream::kFeature)];
  const auto status0 = h.streams[wire::streamIndex(wire::Stream::kStatus)].messages;
  const auto can0 = h.can_feature_frames, sync0 = h.can_time_syncs, health0 = h.can_health_frames;
  const auto bits0 = rig.board().can.busBits();
  const int frames = 60 * 1900;
  for (int i = 0; i < frames; ++i) {
    rig.step(p);
    ASSERT_TRUE(rig.host().features->hasContact()) << "contact lost after " << i << " frames";
  }
  const auto end = *rig.host().features;
  // The baseline did not eat the contact: pressure within 5 % (the sensor's own drift of
  // 0.2 counts/s adds a little), COP within 50 µm.
  EXPECT_NEAR(static_cast<double>(end.pressure), static_cast<double>(start.pressure), 0.05 * start.pressure);
  EXPECT_NEAR(end.cop_x_um, start.cop_x_um, 50);
  EXPECT_NEAR(end.cop_y_um, start.cop_y_um, 50);

  const auto& feat = h.streams[wire::streamIndex(wire::Stream::kFeature)];
  EXPECT_EQ(feat.messages - feat0.messages, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(feat.gaps, 0u);
  EXPECT_EQ(feat.last_sequence, feat0.last_sequence + static_cast<std::uint32_t>(frames));
  const auto& status = h.streams[wire::streamIndex(wire::Stream::kStatus)];
  EXPECT_NEAR(static_cast<double>(status.messages - status0), 600.0, 1.0);  // 10 Hz
  EXPECT_EQ(status.gaps, 0u);
  EXPECT_EQ(rig.decoderStats().crc_errors, 0u);
  EXPECT_EQ(h.decode_errors, 0u);
  EXPECT_EQ(h.can_errors, 0u);
  EXPECT_EQ(h.can_feature_gaps, 0u);
  EXPECT_NEAR(static_cast<double>(h.can_feature_frames - can0), frames, 2.0);  // one may still be on the bus
  EXPECT_NEAR(static_cast<double>(h.can_time_syncs - sync0), 600.0, 1.0);
  EXPECT_NEAR(static_cast<double>(h.can_health_frames - health0), 600.0, 1.0);
  ASSERT_TRUE(h.status.has_value());
  EXPECT_EQ(h.status->scan_overruns, 0u);
  for (const auto d : h.status->dropped) EXPECT_EQ(d, 0u);
  EXPECT_EQ(h.status->dropped_can, 0u);
  // Bus load of the CAN stream ≈ 25 % at 1 Mbit/s (DESIGN.md §4).
  const double load = static_cast<double>(rig.board().can.busBits() - bits0) / (frames * 526e-6 * 1e6);
  EXPECT_GT(load, 0.2);
  EXPECT_LT(load, 0.3);
  // After release, the contact ends and tracking resumes.
  for (int i = 0; i < 2000; ++i) rig.stepNoContact();
  EXPECT_FALSE(rig.host().features->hasContact());
}

// A probe circling and lifting: the stream stays contiguous across contact changes.
TEST(FilStream, MovingProbeTenSecondsContiguous) {
  FilRig rig(calibratedConfig());
  const int frames = 10 * 1900;
  for (int i = 0; i < frames; ++i) {
    const double t = i / 1900.0;
    const bool down = std::fmod(t, 2.0) > 0.5;
    const fwsim::Probe p{8.0 * std::cos(0.7 * t), 8.0 * std::sin(0.7 * t), down ? 1.0 : 0.0, 1.0};
    rig.step(p);
  }
  const auto& feat = rig.host().streams[wire::streamIndex(wire::Stream::kFeature)];
  EXPECT_EQ(feat.messages, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(feat.gaps, 0u);
  EXPECT_EQ(rig.host().can_feature_gaps, 0u);
  EXPECT_EQ(rig.host().decode_errors, 0u);
}

TEST(FilStream, BackPressureDropsAreCountedAndTheScanGoesOn) {
  fwsim::FilRigConfig c = calibratedConfig();
  FilRig rig(c);
  settle(rig);
  // The host stops reading USB (the FIFO fills) and the CAN bus goes off: the scan must go on.
  rig.board().can.setBusOff(true);
  const auto processed0 = rig.device().framesProcessed();
  // Deliver frames without letting the rig decode (simulate a stalled host).
  geometry::TaxelFrame raw;
  for (int i = 0; i < 4000; ++i) {
    rig.sensor().render({}, rig.timeS(), raw);
    (void)rig.board().scan.deliver(raw, rig.timeUs());
    rig.board().clock.advance(526);
    rig.device().poll();
  }
  EXPECT_EQ(rig.device().framesProcessed() - processed0, 4000u);
  const auto s = rig.device().statusReport();
  EXPECT_GT(s.dropped[wire::streamIndex(wire::Stream::kFeature)], 0u);
  EXPECT_GT(s.dropped_can, 0u);
  EXPECT_EQ(s.scan_overruns, 0u);
  // The host resumes: the sequence gaps it sees are exactly the drops the device counted.
  rig.board().can.setBusOff(false);
  rig.pollOnly();
  for (int i = 0; i < 10; ++i) rig.stepNoContact();
  const auto& feat = rig.host().streams[wire::streamIndex(wire::Stream::kFeature)];
  EXPECT_EQ(feat.gaps, rig.device().statusReport().dropped[wire::streamIndex(wire::Stream::kFeature)]);
}

TEST(FilStream, ConsumerLateIsAnOverrunNeverAnOverwrite) {
  FilRig rig(calibratedConfig());
  settle(rig);
  geometry::TaxelFrame raw;
  // Six frames complete before the main loop runs: four slots hold the oldest, two are overruns.
  const std::uint32_t next_seq = rig.host().streams[0].last_sequence + 1;
  for (int i = 0; i < 6; ++i) {
    rig.sensor().render({}, rig.timeS(), raw);
    raw[0] = static_cast<std::uint16_t>(3000 + i);
    (void)rig.board().scan.deliver(raw, rig.timeUs() + static_cast<std::uint64_t>(i) * 526);
  }
  rig.pollOnly();
  EXPECT_EQ(rig.device().statusReport().scan_overruns, 2u);
  EXPECT_EQ(rig.host().streams[0].last_sequence, next_seq + 3);  // four frames streamed
  EXPECT_EQ(rig.device().lastFrame().raw[0], 3003);              // the fourth frame, not the sixth
}

}  // namespace
}  // namespace selftouch::fil
