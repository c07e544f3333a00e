// Single-writer, multi-reader seqlock: the latest value of a plain-data T, published by one writer
// thread and read by any number of readers (e.g. the real-time control thread) that never block the
// writer and never take a lock. Used for every cross-thread latest-value hand-off on the host
// (SensorClient, FriClient, SimulatedKrc).
//
// Real-time contract:
//  - store() is wait-free (one writer thread only; a store is a copy of sizeof(T) bytes).
//  - tryLoad() is wait-free: one attempt, false only when the writer was in the middle of a store.
//  - load() retries until it gets a consistent copy; it is lock-free (it can only retry while the
//    writer keeps storing).
//  - Nothing allocates or throws.
// The payload is stored as relaxed atomic 64-bit words and fences order the words against the
// sequence counter, so there is no data race in the C++ memory model (ThreadSanitizer agrees).
//
// Versions: version() is the number of completed store() calls (0 = never stored; the value is then
// T{}). load(T&) returns the version of the copy it made, so a reader can tell a fresh value from
// one it has already seen.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace selftouch::host {

template <typename T>
class Seqlock {
  // Payloads are copied bytewise, so they must be plain data: no pointers to themselves, no owning
  // members. Plain structs and std::array are trivially copyable; fixed-size Eigen matrices are
  // plain data too but have user-provided copy operations, so they are not formally trivially
  // copyable — hence the weaker check (a type with an owning member has a non-trivial destructor).
  static_assert(std::is_trivially_destructible_v<T> && std::is_default_constructible_v<T>,
                "Seqlock payloads must be plain data (trivially destructible, default constructible)");
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);
  using Words = std::array<std::uint64_t, kWords>;

 public:
  /// Holds T{} at version 0.
  Seqlock() noexcept {
    const T init{};
    const Words w = toWords(init);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(w[i], std::memory_order_relaxed);
  }

  Seqlock(const Seqlock&) = delete;
  Seqlock& operator=(const Seqlock&) = delete;

  /// Writer side: one thread only.
  void store(const T& value) noexcept {
    const Words w = toWords(value);
    const std::uint64_t s = sequence_.load(std::memory_order_relaxed);
    sequence_.store(s + 1, std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    for (std::size_t i = 0; i < kWords; ++i) words_[i].store(w[i], std::memory_order_relaxed);
    sequence_.store(s + 2, std::memory_order_release);
  }

  /// One attempt; false if a store was in progress (out is then unchanged).
  [[nodiscard]] bool tryLoad(T& out) const noexcept { return tryLoadVersioned(out) != kBusy; }

  /// Retries until consistent; returns the version of the copy (0 = never stored).
  std::uint64_t load(T& out) const noexcept {
    for (;;) {
      const std::uint64_t v = tryLoadVersioned(out);
      if (v != kBusy) return v;
    }
  }

  /// Retries until consistent.
  [[nodiscard]] T load() const noexcept {
    T out{};
    (void)load(out);
    return out;
  }

  /// Number of completed stores.
  [[nodiscard]] std::uint64_t version() const noexcept {
    return sequence_.load(std::memory_order_acquire) / 2;
  }

 private:
  static constexpr std::uint64_t kBusy = ~std::uint64_t{0};

  static Words toWords(const T& value) noexcept {
    Words w{};
    std::memcpy(w.data(), static_cast<const void*>(&value), sizeof(T));
    return w;
  }

  // The version of the copy written to out, or kBusy (out unchanged) if a store was in progress.
  std::uint64_t tryLoadVersioned(T& out) const noexcept {
    const std::uint64_t s0 = sequence_.load(std::memory_order_acquire);
    if ((s0 & 1U) != 0) return kBusy;
    Words w;
    for (std::size_t i = 0; i < kWords; ++i) w[i] = words_[i].load(std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_acquire);
    if (sequence_.load(std::memory_order_relaxed) != s0) return kBusy;
    std::memcpy(static_cast<void*>(&out), w.data(), sizeof(T));
    return s0 / 2;
  }

  std::atomic<std::uint64_t> sequence_{0};
  std::array<std::atomic<std::uint64_t>, kWords> words_;
};

}  // namespace selftouch::host
