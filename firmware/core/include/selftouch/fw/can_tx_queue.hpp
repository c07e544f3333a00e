// Software CAN transmit queue in front of the controller's (three) mailboxes.
//
// push() never blocks: when the queue is full the frame is dropped and counted. drain() moves
// queued frames into the link until it refuses one (mailboxes busy) — called from every poll().
// Contexts: main loop only.
#pragma once

#include <cstdint>

#include "selftouch/hal/can_link.hpp"

namespace selftouch::fw {

template <std::uint32_t N>
class CanTxQueue {
  static_assert((N & (N - 1)) == 0, "capacity must be a power of two");

 public:
  bool push(const hal::CanFrame& frame) {
    if (tail_ - head_ >= N) {
      ++dropped_;
      return false;
    }
    frames_[tail_++ & (N - 1)] = frame;
    return true;
  }
  /// Hands frames to the link; returns how many were accepted. A link that is unavailable (bus off)
  /// drops the frames it cannot take once the queue is full — nothing ever blocks.
  std::uint32_t drain(hal::CanLink& link) {
    std::uint32_t sent = 0;
    while (head_ != tail_) {
      const Status s = link.send(frames_[head_ & (N - 1)]);
      if (!s.isOk()) break;
      ++head_;
      ++sent;
    }
    return sent;
  }
  [[nodiscard]] std::uint32_t size() const { return tail_ - head_; }
  [[nodiscard]] std::uint32_t dropped() const { return dropped_; }
  void resetDropped() { dropped_ = 0; }

 private:
  hal::CanFrame frames_[N]{};
  std::uint32_t head_ = 0;
  std::uint32_t tail_ = 0;
  std::uint32_t dropped_ = 0;
};

}  // namespace selftouch::fw
