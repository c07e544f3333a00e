// A scope in which the heap must stay untouched: Eigen's malloc check is armed (a dynamic-size
// Eigen allocation aborts) and every global operator new is counted (alloc_counter.hpp).
#pragma once

#include <Eigen/Core>

#include "alloc_counter.hpp"

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "EIGEN_RUNTIME_NO_MALLOC must be defined (a public definition of the library under test)"
#endif

namespace selftouch::test {

class NoMallocScope {
 public:
  NoMallocScope() noexcept { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMallocScope() { Eigen::internal::set_is_malloc_allowed(true); }
  NoMallocScope(const NoMallocScope&) = delete;
  NoMallocScope& operator=(const NoMallocScope&) = delete;

  /// Global operator new calls since the scope began.
  [[nodiscard]] long allocations() const noexcept { return counter_.allocations(); }

 private:
  AllocationCounter counter_;
};

}  // namespace selftouch::test
