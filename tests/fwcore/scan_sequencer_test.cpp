#include "selftouch/fw/scan_sequencer.hpp"

#include <gtest/gtest.h>

#include "selftouch/fw/can_tx_queue.hpp"
#include "selftouch/hal/spsc_ring.hpp"

namespace selftouch::fw {
namespace {

// A driver that records start/stop; rows are played by the test through the sink.
class FakeDriver final : public hal::ScanDriver {
 public:
  Status start(const hal::ScanTiming& timing, hal::ScanSink& sink) override {
    timing_ = timing;
    sink_ = &sink;
    return Status::ok();
  }
  void stop() override { sink_ = nullptr; }
  void row(int r, std::uint16_t base, std::uint64_t t_us) {
    std::uint16_t cols[16];
    // Conversion k carries the value of column column_order[k].
    for (int k = 0; k < 16; ++k)
      cols[k] = static_cast<std::uint16_t>(base + r * 16 + timing_.column_order[k]);
    sink_->onRowCaptured(r, cols, t_us);
  }
  void frame(std::uint16_t base, std::uint64_t t_us) {
    for (int k = 0; k < 16; ++k) row(timing_.row_order[k], base, t_us + static_cast<std::uint64_t>(k));
  }
  hal::ScanTiming timing_{};
  hal::ScanSink* sink_ = nullptr;
};

TEST(SpscRing, PushPopFullEmpty) {
  hal::SpscRing<int, 4> ring;
  int v = 0;
  EXPECT_FALSE(ring.pop(v));
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(ring.push(i));
  EXPECT_FALSE(ring.push(9));
  EXPECT_EQ(ring.size(), 4u);
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(ring.pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_TRUE(ring.empty());
}

TEST(ScanSequencer, AssemblesFramesInTaxelOrderDespiteMuxOrder) {
  ScanSequencer seq;
  hal::ScanTiming t;
  for (int k = 0; k < 16; ++k) {
    t.column_order[k] = static_cast<std::uint8_t>((k * 5) % 16);  // a scrambled mux
    t.row_order[k] = static_cast<std::uint8_t>(15 - k);
  }
  ASSERT_TRUE(seq.configure(t).isOk());
  FakeDriver drv;
  ASSERT_TRUE(seq.start(drv).isOk());
  drv.frame(100, 5000);
  const hal::ScanFrame* f = seq.acquire();
  ASSERT_NE(f, nullptr);
  for (int i = 0; i < 256; ++i) EXPECT_EQ(f->raw[static_cast<std::size_t>(i)], 100 + i);
  EXPECT_EQ(f->capture_us, 5000u);
  EXPECT_EQ(f->index, 0u);
  seq.release();
  EXPECT_EQ(seq.acquire(), nullptr);
}

TEST(ScanSequencer, RejectsNonPermutationsAndBadTiming) {
  ScanSequencer seq;
  hal::ScanTiming t;
  t.column_order[3] = 2;
  EXPECT_EQ(seq.configure(t).code(), StatusCode::kInvalidArgument);
  hal::ScanTiming t2;
  t2.frame_period_us = 50;
  EXPECT_EQ(seq.configure(t2).code(), StatusCode::kOutOfRange);
}

TEST(ScanSequencer, OverrunDropsTheNewFrameAndKeepsTheUnconsumedOnes) {
  ScanSequencer seq;
  FakeDriver drv;
  ASSERT_TRUE(seq.start(drv).isOk());
  // The consumer does not run: 4 slots fill, frame 5 and 6 are overruns.
  for (int n = 0; n < 6; ++n)
    drv.frame(static_cast<std::uint16_t>(n * 1000), static_cast<std::uint64_t>(n) * 526);
  EXPECT_EQ(seq.overruns(), 2u);
  EXPECT_EQ(seq.lateFrames(), 3u);
  EXPECT_EQ(seq.framesStarted(), 6u);
  for (std::uint32_t n = 0; n < 4; ++n) {
    const hal::ScanFrame* f = seq.acquire();
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->index, n);  // the old frames, intact and in order
    EXPECT_EQ(f->raw[0], n * 1000);
    seq.release();
  }
  EXPECT_EQ(seq.acquire(), nullptr);
  drv.frame(7000, 9999);
  const hal::ScanFrame* f = seq.acquire();
  ASSERT_NE(f, nullptr);
  EXPECT_EQ(f->index, 6u);  // indices 4 and 5 were lost: the gap is visible
  seq.release();
}

TEST(ScanSequencer, MissingRowAbortsTheFrame) {
  ScanSequencer seq;
  FakeDriver drv;
  ASSERT_TRUE(seq.start(drv).isOk());
  for (int r = 0; r < 16; ++r) {
    if (r != 7) drv.row(r, 0, 0);
  }
  EXPECT_EQ(seq.sequenceErrors(), 1u);
  EXPECT_EQ(seq.acquire(), nullptr);
  // A frame that never finishes is abandoned when the next one starts.
  for (int r = 0; r < 5; ++r) drv.row(r, 0, 0);
  drv.frame(1, 1);
  EXPECT_EQ(seq.sequenceErrors(), 2u);
  ASSERT_NE(seq.acquire(), nullptr);
  seq.release();
}

TEST(ScanSequencer, StopForgetsPartialFrame) {
  ScanSequencer seq;
  FakeDriver drv;
  ASSERT_TRUE(seq.start(drv).isOk());
  for (int r = 0; r < 8; ++r) drv.row(r, 0, 0);
  seq.stop(drv);
  ASSERT_TRUE(seq.start(drv).isOk());
  for (int n = 0; n < 4; ++n) drv.frame(0, 0);  // all 4 slots usable again
  EXPECT_EQ(seq.overruns(), 0u);
}

class FakeCan final : public hal::CanLink {
 public:
  Status send(const hal::CanFrame&) override {
    if (free_ == 0) return StatusCode::kResourceExhausted;
    --free_;
    ++sent_;
    return Status::ok();
  }
  bool receive(hal::CanFrame&) override { return false; }
  int free_ = 3;
  int sent_ = 0;
};

TEST(CanTxQueue, NeverBlocksAndCountsDrops) {
  CanTxQueue<4> q;
  FakeCan can;
  hal::CanFrame f;
  for (int i = 0; i < 6; ++i) (void)q.push(f);
  EXPECT_EQ(q.dropped(), 2u);
  EXPECT_EQ(q.drain(can), 3u);  // three mailboxes
  EXPECT_EQ(q.size(), 1u);
  can.free_ = 3;
  EXPECT_EQ(q.drain(can), 1u);
  EXPECT_EQ(can.sent_, 4);
}

}  // namespace
}  // namespace selftouch::fw
