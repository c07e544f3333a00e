// Heap-allocation counting for the no-malloc tests (tests/robot, tests/control). Linking
// selftouch::test_no_malloc replaces the global operator new/delete (every form: plain, array,
// nothrow, over-aligned) with versions that count each allocation, so a real-time path can be proven
// to allocate nothing, including in code that Eigen's malloc check does not see (std containers,
// std::function, exceptions' messages...). The same library runs positive controls in every binary
// that links it (NoMallocControls.*): an intentional allocation must be counted.
#pragma once

namespace selftouch::test {

/// Allocations through the global operator new since program start, all threads.
[[nodiscard]] long heapAllocations() noexcept;

/// Counts the allocations since construction.
class AllocationCounter {
 public:
  AllocationCounter() noexcept : start_(heapAllocations()) {}
  [[nodiscard]] long allocations() const noexcept { return heapAllocations() - start_; }

 private:
  long start_;
};

}  // namespace selftouch::test
