// selftouch-kernel-golden: the host side of the ARM/host bit-exactness check. Prints the golden
// frames' features exactly as the ARM image selftouch-fw-kernel-bench.elf does (without timings).
#include <cstdio>

#include "kernel_golden.hpp"

int main() {
  using namespace selftouch;
  golden::Line line;
  for (int i = 0; i < golden::kFrameCount + golden::kStressFrameCount; ++i) {
    geometry::TaxelFrame frame{};
    if (i < golden::kFrameCount) {
      golden::makeFrame(golden::kSeed, i, frame);
    } else {
      golden::makeStressFrame(i - golden::kFrameCount, frame);
    }
    const features::KernelConfig config{golden::kThreshold};
    line.clear();
    golden::formatFrame(line, i, features::computeFeatures(frame, config));
    std::fputs(line.c_str(), stdout);
    line.clear();
    golden::formatFloat(line, i, features::computeFeaturesFloat(frame, config));
    std::fputs(line.c_str(), stdout);
  }
  return 0;
}
