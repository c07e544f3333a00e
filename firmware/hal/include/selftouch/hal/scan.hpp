// Scan hardware and the frame source (DESIGN.md §4).
//
// Two layers:
//  - ScanDriver: the silicon. It drives one row of the resistive matrix, waits the settling time,
//    then captures the 16 column channels (ADC + DMA, triggered by a timer) and reports the row
//    through ScanSink::onRowCaptured() from interrupt context. It knows nothing about frames.
//  - FrameSource: complete frames for the main loop. The portable implementation is
//    fw::ScanSequencer (firmware/core), which is the ScanSink of a ScanDriver: it orders rows,
//    maps capture order to taxel order, timestamps, and hands a slot index to the main loop through
//    a single-producer/single-consumer ring. A frame the main loop has not consumed before the next
//    one is complete is counted as an overrun and the NEW frame is discarded: an unconsumed frame
//    is never silently overwritten.
#pragma once

#include <cstdint>

#include "selftouch/geometry/taxel.hpp"
#include "selftouch/status.hpp"

namespace selftouch::hal {

/// One complete scan: raw ADC counts in taxel order (row-major, geometry::taxelIndex), the capture
/// timestamp (µs, hal::Clock, taken when the first row's conversion started) and a frame index that
/// increments by one per started scan (overrun frames leave gaps, so gaps are visible downstream).
struct ScanFrame {
  geometry::TaxelFrame raw{};
  std::uint64_t capture_us = 0;
  std::uint32_t index = 0;
};

/// Receives row captures. Called by the ScanDriver from INTERRUPT context (ADC/DMA complete):
/// implementations must only copy, timestamp and queue; no blocking, no heap.
class ScanSink {
 public:
  /// `columns[k]` is the k-th conversion of row `row` in capture order (ScanTiming::column_order
  /// maps it to a column). `t_us` is the hal::Clock time of the row's first conversion.
  virtual void onRowCaptured(int row, const std::uint16_t* columns, std::uint64_t t_us) = 0;

 protected:
  ~ScanSink() = default;
};

/// Timing and wiring of one scan. All values validated by ScanSequencer::configure().
struct ScanTiming {
  std::uint32_t frame_period_us = 526;   // 1.9 kHz
  std::uint16_t row_settle_us = 8;       // after a row is driven, before its first conversion
  std::uint8_t discard_conversions = 1;  // conversions thrown away per row after settling (ADC S/H)
  /// column_order[k] = column of the k-th conversion of a row (the analog mux wiring).
  std::uint8_t column_order[geometry::kCols] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
  /// row_order[k] = row driven k-th in a frame.
  std::uint8_t row_order[geometry::kRows] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
};

/// The silicon side of scanning. start()/stop() from the MAIN LOOP; the driver then calls the sink
/// from interrupt context, row by row, in `timing.row_order`, once per frame period.
class ScanDriver {
 public:
  [[nodiscard]] virtual Status start(const ScanTiming& timing, ScanSink& sink) = 0;
  virtual void stop() = 0;

 protected:
  ~ScanDriver() = default;
};

/// Complete frames for the MAIN LOOP (single consumer). Never blocks.
class FrameSource {
 public:
  /// Oldest completed, unconsumed frame, or nullptr. The frame stays valid (and its slot stays
  /// owned by the consumer) until release().
  [[nodiscard]] virtual const ScanFrame* acquire() = 0;
  /// Gives the slot of the last acquire()d frame back to the producer.
  virtual void release() = 0;
  /// Frames discarded because the consumer was late (monotonic; main loop only).
  [[nodiscard]] virtual std::uint32_t overruns() const = 0;

 protected:
  ~FrameSource() = default;
};

}  // namespace selftouch::hal
