// Single-writer, multi-reader seqlock for trivially copyable values: the writer never blocks or
// waits, readers retry while a write is in progress (wait-free writer, lock-free readers). The
// payload is stored as relaxed atomic 64-bit words, so there is no data race in the C++ memory
// model (and ThreadSanitizer agrees); fences order the words against the sequence counter.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace selftouch::fri {

template <typename T>
class Seqlock {
  // Payloads are copied bytewise: they must hold no pointers or owning members (plain structs,
  // std::array, fixed-size Eigen matrices). Eigen types are not formally trivially copyable, hence
  // the weaker check.
  static_assert(std::is_trivially_destructible_v<T>, "Seqlock payloads must be plain data");
  static constexpr std::size_t kWords = (sizeof(T) + 7) / 8;

 public:
  Seqlock() {
    const T init{};
    store(init);
  }

  /// Writer side (one thread only). Real-time safe: no allocation, no blocking.
  void store(const T& value) {
    std::array<std::uint64_t, kWords> buf{};
    std::memcpy(buf.data(), static_cast<const void*>(&value), sizeof(T));
    const std::uint64_t s = seq_.load(std::memory_order_relaxed);
    seq_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(buf[i], std::memory_order_relaxed);
    seq_.store(s + 2, std::memory_order_release);
  }

  /// Reader side (any thread). Returns the number of completed writes at the time of the copy
  /// (0 = never written since construction... the constructor's store counts as none).
  std::uint64_t load(T& out) const {
    std::array<std::uint64_t, kWords> buf{};
    for (;;) {
      const std::uint64_t s1 = seq_.load(std::memory_order_acquire);
      if ((s1 & 1U) != 0) continue;
      for (std::size_t i = 0; i < kWords; ++i) buf[i] = words_[i].load(std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_acquire);
      if (seq_.load(std::memory_order_relaxed) == s1) {
        std::memcpy(static_cast<void*>(&out), buf.data(), sizeof(T));
        return s1 / 2 - 1;
      }
    }
  }

  /// Number of completed writes (excluding the constructor's).
  [[nodiscard]] std::uint64_t version() const { return seq_.load(std::memory_order_acquire) / 2 - 1; }

 private:
  std::atomic<std::uint64_t> seq_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_{};
};

}  // namespace selftouch::fri
