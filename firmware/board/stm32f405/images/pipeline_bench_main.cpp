// selftouch-fw-pipeline-bench.elf: the whole firmware core (fw::Device: scan sequencing, pipeline,
// COP correction, USB + CAN encoding) on the Cortex-M4 under QEMU. Runs the fixed frames of
// tests/fwcore/qemu/pipeline_golden (the same source as the host's selftouch-pipeline-golden),
// prints every frame's output for the bit-exactness check (qemu.pipeline_bit_exact) and the SysTick
// ticks of the scan interrupts and of Device::poll() for tools/fw-bench
// ("pipeline_instructions_per_frame", "scan_isr_instructions_per_frame").
#include <cstdint>

#include "pipeline_golden.hpp"
#include "selftouch/board/bench.hpp"
#include "selftouch/board/clock.hpp"
#include "selftouch/board/semihosting.hpp"
#include "selftouch/board/systick.hpp"

extern "C" void HardFault_Handler() {
  selftouch::board::semihosting::write0("fatal: hard fault\n");
  selftouch::board::semihosting::exit(3);
}

namespace {
namespace systick = selftouch::board::systick;
selftouch::board::bench::Measure g_pipeline("pipeline");
selftouch::board::bench::Measure g_scan("scan_isr");
std::uint32_t g_t0 = 0;
bool g_measuring = false;
int g_frame = 0;
}  // namespace

int main() {
  using namespace selftouch;
  systick::start();
  const Status clock = board::clock::bringUp();
  board::semihosting::write0(clock.isOk() ? "clock=pll_168mhz\n" : "clock=hsi_rcc_ready_timeout\n");
  board::bench::reportCalibration();
  pipeline_golden::Hooks hooks;
  hooks.before_scan = [] { g_t0 = systick::now(); };
  hooks.after_scan = [] { g_scan.add(systick::elapsed(g_t0, systick::now())); };
  hooks.before_poll = [] { g_t0 = systick::now(); };
  hooks.after_poll = [] {
    const std::uint32_t t = systick::elapsed(g_t0, systick::now());
    // Only frames after the tare count (the steady state the firmware runs in).
    g_measuring = ++g_frame > pipeline_golden::kTareFrames;
    if (g_measuring) g_pipeline.add(t);
  };
  pipeline_golden::run(hooks, [](const char* line) { board::semihosting::write0(line); });
  g_pipeline.report();
  g_scan.report();
  board::bench::metric("cpu_hz", board::clock::kSysclkHz);
  board::semihosting::write0("done=1\n");
  return 0;
}
