#include "selftouch/fw/scan_sequencer.hpp"

namespace selftouch::fw {
namespace {

bool isPermutation(const std::uint8_t* order, int n) {
  std::uint32_t seen = 0;
  for (int k = 0; k < n; ++k) {
    if (order[k] >= n) return false;
    seen |= 1u << order[k];
  }
  return seen == (1u << n) - 1u;
}

}  // namespace

ScanSequencer::ScanSequencer() {
  for (std::uint8_t s = 0; s < kSlots; ++s) (void)free_.push(s);
}

Status ScanSequencer::configure(const hal::ScanTiming& timing) {
  if (running_) return StatusCode::kFailedPrecondition;
  if (!isPermutation(timing.row_order, geometry::kRows) ||
      !isPermutation(timing.column_order, geometry::kCols)) {
    return StatusCode::kInvalidArgument;
  }
  if (timing.frame_period_us < 100 || timing.row_settle_us * 16u >= timing.frame_period_us) {
    return StatusCode::kOutOfRange;
  }
  timing_ = timing;
  return Status::ok();
}

Status ScanSequencer::start(hal::ScanDriver& driver) {
  if (running_) return Status::ok();
  filling_ = kNone;
  row_pos_ = 0;
  const Status s = driver.start(timing_, *this);
  if (s.isOk()) running_ = true;
  return s;
}

void ScanSequencer::stop(hal::ScanDriver& driver) {
  if (!running_) return;
  driver.stop();
  running_ = false;
  // The driver's interrupt is quiescent now: give a partly filled slot back.
  if (filling_ != kNone) {
    (void)free_.push(filling_);
    filling_ = kNone;
  }
  row_pos_ = 0;
}

void ScanSequencer::onRowCaptured(int row, const std::uint16_t* columns, std::uint64_t t_us) {
  if (row == timing_.row_order[0]) {
    if (filling_ != kNone) {
      // The previous frame never completed (a row went missing): abandon it, reuse its slot.
      sequence_errors_.fetch_add(1, std::memory_order_relaxed);
    } else if (!free_.pop(filling_)) {
      filling_ = kNone;
    }
    const std::uint32_t index = next_index_.fetch_add(1, std::memory_order_relaxed);
    row_pos_ = 0;
    if (filling_ == kNone) {
      overruns_.fetch_add(1, std::memory_order_relaxed);  // consumer late: drop the NEW frame
      return;
    }
    slots_[filling_].index = index;
    slots_[filling_].capture_us = t_us;
  } else if (filling_ == kNone) {
    // Rows of a discarded frame, or rows before the first frame start after start(): ignored.
    return;
  }
  if (row != timing_.row_order[row_pos_]) {
    sequence_errors_.fetch_add(1, std::memory_order_relaxed);
    (void)free_.push(filling_);  // cannot fail: the slot came from this ring
    filling_ = kNone;
    return;
  }
  std::uint16_t* dst = &slots_[filling_].raw[static_cast<std::size_t>(row * geometry::kCols)];
  for (int k = 0; k < geometry::kCols; ++k) dst[timing_.column_order[k]] = columns[k];
  if (++row_pos_ == geometry::kRows) {
    if (!ready_.empty()) late_.fetch_add(1, std::memory_order_relaxed);
    (void)ready_.push(filling_);  // cannot fail: there are only kSlots slots
    completed_.fetch_add(1, std::memory_order_relaxed);
    filling_ = kNone;
    row_pos_ = 0;
  }
}

const hal::ScanFrame* ScanSequencer::acquire() {
  if (held_ != kNone) return &slots_[held_];
  std::uint8_t s = kNone;
  if (!ready_.pop(s)) return nullptr;
  held_ = s;
  return &slots_[s];
}

void ScanSequencer::release() {
  if (held_ == kNone) return;
  (void)free_.push(held_);
  held_ = kNone;
}

void ScanSequencer::resetCounters() {
  overruns_.store(0, std::memory_order_relaxed);
  late_.store(0, std::memory_order_relaxed);
  sequence_errors_.store(0, std::memory_order_relaxed);
  completed_.store(0, std::memory_order_relaxed);
}

}  // namespace selftouch::fw
