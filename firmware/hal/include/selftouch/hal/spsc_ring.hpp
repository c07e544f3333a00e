// Lock-free single-producer/single-consumer ring of small values (frame slot indices).
//
// Contexts: exactly one producer (typically an interrupt handler) calls push(); exactly one consumer
// (the main loop) calls pop()/peek()/size(). Both are wait-free and never block. On a single-core
// Cortex-M4 the 32-bit atomics compile to plain loads/stores with barriers; on the host they are
// real atomics, so the ring is also safe between two threads.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace selftouch::hal {

template <typename T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");

 public:
  static constexpr std::size_t kCapacity = N;

  /// Producer only. Returns false (and stores nothing) when the ring is full.
  bool push(T value) {
    const std::uint32_t head = head_.load(std::memory_order_relaxed);
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail >= N) return false;
    slots_[head & (N - 1)] = value;
    head_.store(head + 1, std::memory_order_release);
    return true;
  }

  /// Consumer only. Returns false when empty.
  bool pop(T& out) {
    const std::uint32_t tail = tail_.load(std::memory_order_relaxed);
    const std::uint32_t head = head_.load(std::memory_order_acquire);
    if (head == tail) return false;
    out = slots_[tail & (N - 1)];
    tail_.store(tail + 1, std::memory_order_release);
    return true;
  }

  /// Consumer only: number of queued items (a snapshot).
  [[nodiscard]] std::size_t size() const {
    return head_.load(std::memory_order_acquire) - tail_.load(std::memory_order_relaxed);
  }
  [[nodiscard]] bool empty() const { return size() == 0; }

  /// Consumer only, and only while the producer is quiescent (e.g. its interrupt is disabled).
  void clear() { tail_.store(head_.load(std::memory_order_acquire), std::memory_order_release); }

 private:
  std::array<T, N> slots_{};
  std::atomic<std::uint32_t> head_{0};
  std::atomic<std::uint32_t> tail_{0};
};

}  // namespace selftouch::hal
