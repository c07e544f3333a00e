// selftouch-fw.elf: startup → bootloader check → clocks → board drivers → main loop (frames from
// the scan engine, watchdog kick). The fwcore Device (firmware/core) takes over the loop body once
// firmware/hal and firmware/core are in main; the board side (this file's drivers) stays.
//
// Built twice from this source:
//  - selftouch-fw.elf (+ .bin): the silicon image. DMA capture, never returns.
//  - selftouch-fw-qemu-smoke.elf (SELFTOUCH_FW_QEMU_SMOKE): the same start-up and drivers on QEMU's
//    netduinoplus2 with the software capture mode (QEMU has no DMA); runs the main loop until
//    kSmokeFrames frames were assembled (bounded), prints key=value lines over semihosting and
//    returns 0 on success, 1 on failure (QEMU's exit code).
#include <cstdint>

#include "selftouch/board/clock.hpp"
#include "selftouch/board/drivers.hpp"
#include "selftouch/board/semihosting.hpp"

namespace board = selftouch::board;

namespace {

#ifdef SELFTOUCH_FW_QEMU_SMOKE
constexpr bool kSmoke = true;
constexpr board::ScanEngine::CaptureMode kCapture = board::ScanEngine::CaptureMode::kSoftware;
#else
constexpr bool kSmoke = false;
constexpr board::ScanEngine::CaptureMode kCapture = board::ScanEngine::CaptureMode::kDma;
#endif

/// Assembles rows into frames (interrupt context: copies and counts only).
class FrameAssembler final : public board::ScanEngine::Sink {
 public:
  void onRowCaptured(int row, const std::uint16_t* columns, std::uint64_t t_us) override {
    if (rows_in_frame_ == 0) frame_start_us_ = t_us;
    for (int c = 0; c < board::ScanEngine::kCols; ++c) raw_[row * board::ScanEngine::kCols + c] = columns[c];
    if (++rows_in_frame_ == board::ScanEngine::kRows) {
      rows_in_frame_ = 0;
      last_frame_us_ = frame_start_us_;
      frames_ = frames_ + 1;
    }
  }
  [[nodiscard]] std::uint32_t frames() const { return frames_; }
  [[nodiscard]] std::uint64_t lastFrameUs() const { return last_frame_us_; }
  [[nodiscard]] std::uint16_t raw(int i) const { return raw_[i]; }

 private:
  int rows_in_frame_ = 0;
  std::uint64_t frame_start_us_ = 0;
  volatile std::uint64_t last_frame_us_ = 0;
  volatile std::uint32_t frames_ = 0;
  volatile std::uint16_t raw_[board::ScanEngine::kRows * board::ScanEngine::kCols]{};
};

board::UsClock g_clock;
board::Watchdog g_watchdog;
board::ScanEngine g_scan(g_clock, kCapture);
FrameAssembler g_frames;

void print(const char* key, std::uint64_t value) {
  char line[64];
  int n = 0;
  for (const char* k = key; *k != 0 && n < 40; ++k) line[n++] = *k;
  line[n++] = '=';
  char digits[21];
  int d = 0;
  do {
    digits[d++] = static_cast<char>('0' + value % 10);
    value /= 10;
  } while (value != 0);
  while (d > 0) line[n++] = digits[--d];
  line[n++] = '\n';
  line[n] = 0;
  board::semihosting::write0(line);
}

}  // namespace

extern "C" void TIM3_IRQHandler() { g_scan.onTimerUpdate(); }
extern "C" void DMA2_Stream0_IRQHandler() { g_scan.onDmaComplete(); }

int main() {
  board::SystemBootloader::checkAndJump();
  const selftouch::Status clocks = board::clock::bringUp();
  g_clock.start();
  g_watchdog.start();
  board::ScanEngine::Timing timing{};
  const selftouch::Status scan = g_scan.start(timing, g_frames);

  if constexpr (!kSmoke) {
    for (;;) {
      g_watchdog.kick();
      // Main loop body: frames are assembled by the scan engine's interrupt; the fwcore Device's
      // poll() goes here.
      asm volatile("wfi");
    }
  }

  // ---- QEMU smoke mode ----
  constexpr std::uint32_t kSmokeFrames = 4;
  constexpr std::uint32_t kMaxIterations = 200'000'000;  // bounded: the test must end
  print("clock_bringup_ok", clocks.isOk() ? 1 : 0);        // 0 on QEMU (RCC reads 0), 1 on silicon
  print("scan_start_ok", scan.isOk() ? 1 : 0);
  const std::uint64_t t0 = g_clock.nowUs();
  std::uint64_t previous = t0;
  bool monotonic = true;
  std::uint32_t iterations = 0;
  while (g_frames.frames() < kSmokeFrames && iterations < kMaxIterations) {
    g_watchdog.kick();
    const std::uint64_t now = g_clock.nowUs();
    if (now < previous) monotonic = false;
    previous = now;
    ++iterations;
  }
  g_scan.stop();
  const std::uint64_t t1 = g_clock.nowUs();
  // QEMU's ADC returns its previous value + 7 (mod 4096) on every read: consecutive conversions of
  // the last frame must show it, proving the values came from ADC1_DR through the capture path.
  std::uint32_t steps_of_7 = 0;
  for (int i = 1; i < 16; ++i) {
    if (((g_frames.raw(i) - g_frames.raw(i - 1)) & 0xfff) == 7) ++steps_of_7;
  }
  print("frames", g_frames.frames());
  print("rows_captured", g_scan.rowsCaptured());
  print("adc_eoc_timeouts", g_scan.conversionTimeouts());
  print("adc_row0_steps_of_7", steps_of_7);
  print("main_loop_iterations", iterations);
  print("clock_us_elapsed", t1 - t0);
  print("clock_monotonic", monotonic ? 1 : 0);
  const bool pass = scan.isOk() && g_frames.frames() >= kSmokeFrames && monotonic && t1 > t0 &&
                    steps_of_7 == 15 && g_frames.lastFrameUs() >= t0;
  print("smoke_pass", pass ? 1 : 0);
  board::semihosting::write0(pass ? "done=1\n" : "done=0\n");
  return pass ? 0 : 1;
}
