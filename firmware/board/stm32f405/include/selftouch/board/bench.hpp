// Instruction-count reporting for QEMU benchmark images (tools/fw-bench reads these lines).
//
// Every image prints `key=value` lines through semihosting; tools/fw-bench collects them:
//   calib.loop_<N>.ticks=T        SysTick ticks of a loop of exactly 2·N instructions
//   calib.overhead.reps=R         back-to-back counter reads ...
//   calib.overhead.ticks_total=T  ... and their total ticks (the cost of one measurement)
//   measure.<name>.count=N        N measured calls of <name>
//   measure.<name>.ticks_total=T  their total ticks, measure.<name>.ticks_max=M the worst one
// fw-bench turns measure.kernel into "instructions_per_frame" and every other measure.<name> into
// "<name>_instructions_per_frame" in its JSON (e.g. measure.pipeline → pipeline_instructions_per_frame).
#pragma once

#include <cstdint>

namespace selftouch::board::bench {

/// Prints `key=value\n` through semihosting.
void metric(const char* key, std::int64_t value);

/// Runs and prints the SysTick calibration (needs systick::start() first).
void reportCalibration();

/// Accumulates SysTick ticks of repeated calls of one measured piece of code.
class Measure {
 public:
  explicit Measure(const char* name) : name_(name) {}
  void add(std::uint32_t ticks) {
    total_ += ticks;
    ++count_;
    if (ticks > max_) max_ = ticks;
  }
  /// Prints measure.<name>.count / .ticks_total / .ticks_max.
  void report() const;

 private:
  const char* name_;
  std::uint64_t total_ = 0;
  std::uint32_t count_ = 0;
  std::uint32_t max_ = 0;
};

}  // namespace selftouch::board::bench
