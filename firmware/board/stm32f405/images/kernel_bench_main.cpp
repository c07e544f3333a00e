// selftouch-fw-kernel-bench.elf: the feature kernel on the Cortex-M4 under QEMU (DESIGN.md §7,
// tier 3). Runs the golden frames (tests/qemu/shared, the same source as the host's
// selftouch-kernel-golden), prints every frame's features for the bit-exactness check
// (tests/qemu) and the SysTick ticks of every call for tools/fw-bench (board/bench.hpp).
#include <cstdint>

#include "kernel_golden.hpp"
#include "selftouch/board/bench.hpp"
#include "selftouch/board/clock.hpp"
#include "selftouch/board/semihosting.hpp"
#include "selftouch/board/systick.hpp"
#include "selftouch/features/kernel.hpp"

extern "C" void HardFault_Handler() {
  selftouch::board::semihosting::write0("fatal: hard fault\n");
  selftouch::board::semihosting::exit(3);
}

int main() {
  using namespace selftouch;
  namespace systick = board::systick;
  systick::start();
  const Status clock = board::clock::bringUp();
  board::semihosting::write0(clock.isOk() ? "clock=pll_168mhz\n" : "clock=hsi_rcc_ready_timeout\n");
  board::bench::reportCalibration();

  const features::KernelConfig config{golden::kThreshold};
  board::bench::Measure kernel("kernel");
  board::bench::Measure float_reference("float_reference");
  board::bench::Measure stress("stress");  // adversarial frames: the worst case, reported apart
  golden::Line line;
  for (int i = 0; i < golden::kFrameCount + golden::kStressFrameCount; ++i) {
    const bool is_stress = i >= golden::kFrameCount;
    geometry::TaxelFrame frame;
    if (is_stress) {
      golden::makeStressFrame(i - golden::kFrameCount, frame);
    } else {
      golden::makeFrame(golden::kSeed, i, frame);
    }
    const std::uint32_t t0 = systick::now();
    const features::ContactFeatures fixed = features::computeFeatures(frame, config);
    const std::uint32_t t1 = systick::now();
    const features::FloatFeatures ref = features::computeFeaturesFloat(frame, config);
    const std::uint32_t t2 = systick::now();
    if (is_stress) {
      stress.add(systick::elapsed(t0, t1));
    } else {
      kernel.add(systick::elapsed(t0, t1));
      float_reference.add(systick::elapsed(t1, t2));
    }
    line.clear();
    golden::formatFrame(line, i, fixed);
    board::semihosting::write0(line.c_str());
    line.clear();
    golden::formatFloat(line, i, ref);
    board::semihosting::write0(line.c_str());
    line.clear();
    line.text("ticks ")
        .integer(i)
        .text(" kernel=")
        .integer(systick::elapsed(t0, t1))
        .text(" float=")
        .integer(systick::elapsed(t1, t2))
        .text("\n");
    board::semihosting::write0(line.c_str());
  }
  kernel.report();
  float_reference.report();
  stress.report();
  board::bench::metric("cpu_hz", board::clock::kSysclkHz);
  board::semihosting::write0("done=1\n");
  return 0;
}
