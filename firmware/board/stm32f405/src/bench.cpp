#include "selftouch/board/bench.hpp"

#include "selftouch/board/semihosting.hpp"
#include "selftouch/board/systick.hpp"
#include "selftouch/fixed_text.hpp"

namespace selftouch::board::bench {
namespace {
using Text = FixedText<128>;
}  // namespace

void metric(const char* key, std::int64_t value) {
  Text t;
  t.text(key).text("=").integer(value).text("\n");
  semihosting::write0(t.c_str());
}

void reportCalibration() {
  constexpr std::uint32_t kLoops[] = {1000, 10000, 100000};
  for (std::uint32_t n : kLoops) {
    const std::uint32_t ticks = systick::calibrationLoop(n);
    Text key;
    key.text("calib.loop_").integer(static_cast<std::int64_t>(n)).text(".ticks");
    metric(key.c_str(), ticks);
  }
  constexpr int kReps = 1000;
  std::uint32_t total = 0;
  for (int i = 0; i < kReps; ++i) {
    const std::uint32_t t0 = systick::now();
    const std::uint32_t t1 = systick::now();
    total += systick::elapsed(t0, t1);
  }
  metric("calib.overhead.reps", kReps);
  metric("calib.overhead.ticks_total", total);
}

void Measure::report() const {
  Text key;
  key.text("measure.").text(name_).text(".count");
  metric(key.c_str(), count_);
  Text total;
  total.text("measure.").text(name_).text(".ticks_total");
  metric(total.c_str(), static_cast<std::int64_t>(total_));
  Text max;
  max.text("measure.").text(name_).text(".ticks_max");
  metric(max.c_str(), max_);
}

}  // namespace selftouch::board::bench
