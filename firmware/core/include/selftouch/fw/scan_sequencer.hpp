// Scan sequencing: the portable half of scanning (hal/scan.hpp explains the split).
//
// The ScanDriver reports rows from interrupt context (onRowCaptured); the sequencer checks that they
// arrive in ScanTiming::row_order, maps capture order to columns, fills a free frame slot and, when
// the last row is in, hands the slot index to the main loop through an SPSC ring. The main loop
// acquire()s and release()s frames (hal::FrameSource).
//
// Slots: kSlots frame buffers circulate between a "free" ring (main → ISR) and a "ready" ring
// (ISR → main). When a frame starts and no slot is free, the consumer is late: the frame is
// discarded and counted as an overrun (the unconsumed frames are kept, never overwritten); its index
// is still used up, so the gap is visible downstream. A frame that completes while an earlier one
// still waits is counted as "late" (the main loop is behind but nothing was lost yet).
// A row out of order (a glitch or a missed DMA interrupt) aborts the frame: counted in
// sequence_errors and discarded.
#pragma once

#include <atomic>
#include <cstdint>

#include "selftouch/hal/scan.hpp"
#include "selftouch/hal/spsc_ring.hpp"

namespace selftouch::fw {

class ScanSequencer final : public hal::ScanSink, public hal::FrameSource {
 public:
  static constexpr std::uint32_t kSlots = 4;

  ScanSequencer();

  /// Validates and adopts the timing (row/column orders must be permutations; period ≥ 100 µs;
  /// settling shorter than a sixteenth of the period). MAIN LOOP, while stopped.
  [[nodiscard]] Status configure(const hal::ScanTiming& timing);
  [[nodiscard]] const hal::ScanTiming& timing() const { return timing_; }

  /// Starts/stops the driver (MAIN LOOP). stop() also forgets a partly captured frame.
  [[nodiscard]] Status start(hal::ScanDriver& driver);
  void stop(hal::ScanDriver& driver);
  [[nodiscard]] bool running() const { return running_; }

  // hal::ScanSink — INTERRUPT context.
  void onRowCaptured(int row, const std::uint16_t* columns, std::uint64_t t_us) override;

  // hal::FrameSource — MAIN LOOP.
  [[nodiscard]] const hal::ScanFrame* acquire() override;
  void release() override;
  [[nodiscard]] std::uint32_t overruns() const override { return overruns_.load(std::memory_order_relaxed); }

  [[nodiscard]] std::uint32_t lateFrames() const { return late_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t sequenceErrors() const {
    return sequence_errors_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] std::uint32_t framesStarted() const { return next_index_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint32_t framesCompleted() const { return completed_.load(std::memory_order_relaxed); }
  /// Zeroes the counters (not the frame index). MAIN LOOP.
  void resetCounters();

 private:
  static constexpr std::uint8_t kNone = 0xFF;
  hal::ScanTiming timing_{};
  hal::ScanFrame slots_[kSlots]{};
  hal::SpscRing<std::uint8_t, kSlots> free_;   // main → ISR
  hal::SpscRing<std::uint8_t, kSlots> ready_;  // ISR → main
  // ISR-owned state.
  std::uint8_t filling_ = kNone;
  std::uint8_t row_pos_ = 0;  // rows of the current frame received so far
  // Main-owned state.
  std::uint8_t held_ = kNone;
  bool running_ = false;
  // Counters written by the ISR, read by the main loop.
  std::atomic<std::uint32_t> next_index_{0};
  std::atomic<std::uint32_t> completed_{0};
  std::atomic<std::uint32_t> overruns_{0};
  std::atomic<std::uint32_t> late_{0};
  std::atomic<std::uint32_t> sequence_errors_{0};
};

}  // namespace selftouch::fw
