#include "selftouch/board/bench.hpp"

#include "selftouch/board/semihosting.hpp"
#include "selftouch/board/systick.hpp"

namespace selftouch::board::bench {
namespace {

class Text {
 public:
  Text& add(const char* s) {
    while (*s != '\0' && size_ + 1 < sizeof(buffer_)) buffer_[size_++] = *s++;
    buffer_[size_] = '\0';
    return *this;
  }
  Text& add(std::int64_t v) {
    char digits[24];
    int n = 0;
    std::uint64_t u = v < 0 ? 0u - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
    do {
      digits[n++] = static_cast<char>('0' + u % 10u);
      u /= 10u;
    } while (u != 0);
    if (v < 0) add("-");
    while (n > 0 && size_ + 1 < sizeof(buffer_)) buffer_[size_++] = digits[--n];
    buffer_[size_] = '\0';
    return *this;
  }
  [[nodiscard]] const char* c_str() const { return buffer_; }

 private:
  char buffer_[128] = {};
  std::size_t size_ = 0;
};

}  // namespace

void metric(const char* key, std::int64_t value) {
  Text t;
  t.add(key).add("=").add(value).add("\n");
  semihosting::write0(t.c_str());
}

void reportCalibration() {
  constexpr std::uint32_t kLoops[] = {1000, 10000, 100000};
  for (std::uint32_t n : kLoops) {
    const std::uint32_t ticks = systick::calibrationLoop(n);
    Text key;
    key.add("calib.loop_").add(static_cast<std::int64_t>(n)).add(".ticks");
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
  key.add("measure.").add(name_).add(".count");
  metric(key.c_str(), count_);
  Text total;
  total.add("measure.").add(name_).add(".ticks_total");
  metric(total.c_str(), static_cast<std::int64_t>(total_));
  Text max;
  max.add("measure.").add(name_).add(".ticks_max");
  metric(max.c_str(), max_);
}

}  // namespace selftouch::board::bench
