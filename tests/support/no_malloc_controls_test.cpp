// Positive controls, compiled into every no-malloc test binary: the counting operator new is the one
// linked in and sees every kind of allocation, and Eigen's malloc check is armed. Without these a
// "zero allocations" result could mean the counter is not in the binary at all.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "no_malloc_scope.hpp"

namespace selftouch::test {
namespace {

// Keeps the optimiser from eliding a new/delete pair (allowed for new-expressions since C++14).
std::atomic<void*> g_escape{nullptr};
void escape(void* p) { g_escape.store(p, std::memory_order_relaxed); }

TEST(NoMallocControls, IntentionalAllocationsAreCounted) {
  AllocationCounter counter;
  auto* one = new int(3);
  escape(one);
  EXPECT_EQ(counter.allocations(), 1);
  auto* many = new int[16];
  escape(many);
  EXPECT_EQ(counter.allocations(), 2);
  struct alignas(64) Wide {
    double d[8];
  };
  auto* wide = new Wide{};  // over-aligned: operator new(size_t, align_val_t)
  escape(wide);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(wide) % 64, 0u);
  EXPECT_EQ(counter.allocations(), 3);
  auto* nothrow = new (std::nothrow) int(4);
  escape(nothrow);
  EXPECT_EQ(counter.allocations(), 4);
  delete one;
  delete[] many;
  delete wide;
  delete nothrow;
  EXPECT_EQ(counter.allocations(), 4);  // frees are not allocations
}

TEST(NoMallocControls, StandardLibraryAllocationsAreCounted) {
  AllocationCounter counter;
  {
    std::vector<double> v(100);
    escape(v.data());
    std::string s(200, 'x');  // beyond the small-string buffer
    escape(s.data());
  }
  EXPECT_EQ(counter.allocations(), 2);
}

TEST(NoMallocControls, AllocationsOnAnotherThreadAreCounted) {
  std::atomic<bool> go{false};
  std::thread t([&go] {
    while (!go) std::this_thread::yield();
    auto p = std::make_unique<long>(5);
    escape(p.get());
  });
  AllocationCounter counter;  // after std::thread allocated its state
  go = true;
  t.join();
  EXPECT_EQ(counter.allocations(), 1);
}

TEST(NoMallocControls, ScopeCountsAnAllocation) {
  NoMallocScope scope;
  auto p = std::make_unique<int>(1);
  escape(p.get());
  EXPECT_EQ(scope.allocations(), 1);
}

TEST(NoMallocControlsDeathTest, EigenCheckIsArmed) {
  // A dynamic-size matrix inside the scope must trip Eigen's check.
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        NoMallocScope scope;
        Eigen::MatrixXd m(20, 20);
        m.setZero();
        escape(m.data());
      },
      "");
}

}  // namespace
}  // namespace selftouch::test
