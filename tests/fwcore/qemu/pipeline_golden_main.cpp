// selftouch-pipeline-golden: the host side of the ARM/host bit-exactness check of the whole
// firmware core (qemu.pipeline_bit_exact, tools/fw-bench). Prints what selftouch-fw-pipeline-bench.elf
// prints, without timings.
#include <cstdio>

#include "pipeline_golden.hpp"

int main() {
  selftouch::pipeline_golden::run({}, [](const char* line) { std::fputs(line, stdout); });
  return 0;
}
