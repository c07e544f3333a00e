// The shared single-writer seqlock (host/base): version semantics, plain-data payloads with Eigen
// members (as FriClient's), and a concurrent torn-read stress test.
#include "selftouch/host/seqlock.hpp"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <thread>
#include <type_traits>

namespace selftouch::host {
namespace {

struct Defaults {
  std::uint32_t a = 7;
  double b = -1.5;
};

// Like fri::Measurement: fixed-size Eigen members, not formally trivially copyable.
struct EigenPayload {
  Eigen::Matrix<double, 7, 1> q = Eigen::Matrix<double, 7, 1>::Zero();
  Eigen::Matrix<double, 6, 1> wrench = Eigen::Matrix<double, 6, 1>::Zero();
  std::uint64_t cycle = 0;
};
static_assert(!std::is_trivially_copyable_v<EigenPayload>,
              "the test must cover the non-trivially-copyable case");

TEST(SeqlockTest, FreshLockHoldsDefaultValueAtVersionZero) {
  const Seqlock<Defaults> lock;
  EXPECT_EQ(lock.version(), 0u);
  Defaults out{0, 0.0};
  EXPECT_EQ(lock.load(out), 0u);
  EXPECT_EQ(out.a, 7u);
  EXPECT_EQ(out.b, -1.5);
}

TEST(SeqlockTest, VersionCountsStoresAndLoadReportsTheCopysVersion) {
  Seqlock<Defaults> lock;
  lock.store(Defaults{1, 1.0});
  lock.store(Defaults{2, 2.0});
  EXPECT_EQ(lock.version(), 2u);
  Defaults out;
  EXPECT_EQ(lock.load(out), 2u);
  EXPECT_EQ(out.a, 2u);
  EXPECT_EQ(lock.load().b, 2.0);
  Defaults tried{0, 0.0};
  ASSERT_TRUE(lock.tryLoad(tried));  // no writer active: the one attempt succeeds
  EXPECT_EQ(tried.a, 2u);
}

TEST(SeqlockTest, RoundTripsEigenPayloads) {
  Seqlock<EigenPayload> lock;
  EigenPayload in;
  in.q << 0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7;
  in.wrench << 1, 2, 3, 4, 5, 6;
  in.cycle = 42;
  lock.store(in);
  EigenPayload out;
  EXPECT_EQ(lock.load(out), 1u);
  EXPECT_EQ(out.q, in.q);
  EXPECT_EQ(out.wrench, in.wrench);
  EXPECT_EQ(out.cycle, 42u);
}

TEST(SeqlockTest, ReaderNeverSeesATornValue) {
  // Five words: a torn copy mixes words of two stores. Store i writes i everywhere, so its version
  // (i) must also match the value the reader copied.
  struct Value {
    std::uint64_t a, b, c, d, e;
  };
  constexpr std::uint64_t kStores = 200000;
  Seqlock<Value> lock;
  std::atomic<bool> started{false};
  std::atomic<bool> done{false};
  std::uint64_t torn = 0, version_mismatch = 0, went_back = 0, reads_during_writes = 0;
  std::thread reader([&] {
    started = true;
    std::uint64_t last = 0;
    do {
      Value v{};
      const std::uint64_t version = lock.load(v);
      if (!done) ++reads_during_writes;
      if (v.a != v.b || v.b != v.c || v.c != v.d || v.d != v.e) ++torn;
      if (version != v.a) ++version_mismatch;
      if (version < last) ++went_back;
      last = version;
      Value t{};
      if (lock.tryLoad(t)) {  // may fail while a store is in progress; a success must be whole
        if (t.a != t.b || t.b != t.c || t.c != t.d || t.d != t.e) ++torn;
      }
    } while (!done);
  });
  // The writer only starts once the reader runs (on a loaded machine the reader thread may
  // otherwise be scheduled after all stores are done, and the test would check nothing).
  while (!started) std::this_thread::yield();
  for (std::uint64_t i = 1; i <= kStores; ++i) {
    lock.store(Value{i, i, i, i, i});
    if ((i & 1023U) == 0) std::this_thread::yield();  // let the reader interleave on one core too
  }
  done = true;
  reader.join();
  EXPECT_EQ(torn, 0u);
  EXPECT_EQ(version_mismatch, 0u);
  EXPECT_EQ(went_back, 0u);
  EXPECT_GT(reads_during_writes, 0u);
  EXPECT_EQ(lock.version(), kStores);
  Value v{};
  EXPECT_TRUE(lock.tryLoad(v));
  EXPECT_EQ(v.e, kStores);
}

}  // namespace
}  // namespace selftouch::host
