#include "selftouch/board/systick.hpp"

namespace selftouch::board::systick {

void start() {
  auto* csr = reinterpret_cast<volatile std::uint32_t*>(kCsr);
  *csr = 0;
  *reinterpret_cast<volatile std::uint32_t*>(kRvr) = kMask;
  *reinterpret_cast<volatile std::uint32_t*>(kCvr) = 0;  // any write clears the counter
  *csr = (1u << 2) | (1u << 0);                          // CLKSOURCE = processor clock, ENABLE
}

std::uint32_t calibrationLoop(std::uint32_t iterations) {
  // Between the two loads of SYST_CVR: 2·iterations instructions (subs + bne per iteration) plus
  // the second load itself; tools/fw-bench accounts for the load the same way as in every
  // measurement (both read the counter with one `ldr`). iterations must be ≥ 1.
  std::uint32_t t0;
  std::uint32_t t1;
  std::uint32_t n = iterations;
  asm volatile(
      "ldr %[t0], [%[cvr]]\n"
      "1: subs %[n], %[n], #1\n"
      "bne 1b\n"
      "ldr %[t1], [%[cvr]]\n"
      : [t0] "=&r"(t0), [t1] "=&r"(t1), [n] "+r"(n)
      : [cvr] "r"(kCvr)
      : "cc", "memory");
  return elapsed(t0, t1);
}

}  // namespace selftouch::board::systick
