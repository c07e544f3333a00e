// Single-writer seqlock: the latest value of a trivially copyable T, published by one writer thread
// and read by any number of readers (e.g. the real-time control thread) that never block the writer
// and never take a lock.
//
// Real-time contract: tryLoad() is wait-free (one attempt; false only when the writer was in the
// middle of a store). load() retries until it gets a consistent copy; it is lock-free (it can only
// retry while the writer keeps storing; a store is a copy of sizeof(T) bytes). Neither allocates.
// The storage is word-wise atomic, so the pattern is free of data races (TSan-clean) as well.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace selftouch::host {

template <typename T>
class Seqlock {
  static_assert(std::is_trivially_copyable_v<T>, "Seqlock holds trivially copyable values only");
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);

 public:
  Seqlock() {
    for (auto& w : words_) w.store(0, std::memory_order_relaxed);
  }

  /// Writer only (one thread).
  void store(const T& value) noexcept {
    std::uint64_t words[kWords] = {};
    std::memcpy(words, &value, sizeof(T));
    const std::uint64_t s = sequence_.load(std::memory_order_relaxed);
    sequence_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(words[i], std::memory_order_relaxed);
    sequence_.store(s + 2, std::memory_order_release);
  }

  /// One attempt; false if a store was in progress (out is then unchanged).
  bool tryLoad(T& out) const noexcept {
    const std::uint64_t s0 = sequence_.load(std::memory_order_acquire);
    if ((s0 & 1u) != 0) return false;
    std::uint64_t words[kWords];
    for (std::size_t i = 0; i < kWords; ++i) words[i] = words_[i].load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (sequence_.load(std::memory_order_relaxed) != s0) return false;
    std::memcpy(&out, words, sizeof(T));
    return true;
  }

  /// Retries until consistent (lock-free, see above).
  T load() const noexcept {
    T out{};
    while (!tryLoad(out)) {
    }
    return out;
  }

  /// Number of completed stores.
  [[nodiscard]] std::uint64_t version() const noexcept {
    return sequence_.load(std::memory_order_acquire) / 2;
  }

 private:
  std::atomic<std::uint64_t> sequence_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_;
};

}  // namespace selftouch::host
