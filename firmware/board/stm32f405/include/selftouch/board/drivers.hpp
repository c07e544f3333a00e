// Board drivers of the STM32F405 (DESIGN.md §4): microsecond clock, independent watchdog, system
// bootloader entry, and the scan engine (TIM3-triggered ADC1 over the 16 column channels, GPIO row
// drive, row settling). Their member functions have the signatures of the fwcore HAL interfaces
// (hal::Clock::nowUs, hal::Watchdog::kick, hal::Bootloader::enter, hal::ScanDriver/ScanSink), so
// the HAL adapters are one-line inheritances once firmware/hal is in main.
//
// Every wait on a hardware bit is bounded (QEMU's RCC, GPIO, DMA, bxCAN, USB OTG and flash interface
// read 0). What QEMU models and what not is stated per driver.
#pragma once

#include <cstdint>

#include "selftouch/board/timing_plan.hpp"
#include "selftouch/status.hpp"

namespace selftouch::board {

/// TIM2 (32-bit) at 1 MHz from the 84 MHz APB1 timer clock, extended to 64 bits on read.
/// Modelled by QEMU (its TIM2 counts at the model's timer clock, so QEMU's "µs" are the model's).
class UsClock {
 public:
  void start();
  /// Monotonic µs; call at least once per 71 minutes (32-bit wrap). Interrupt-safe (masks for two
  /// instructions around the extension).
  [[nodiscard]] std::uint64_t nowUs() const;

 private:
  mutable std::uint32_t last_ = 0;
  mutable std::uint32_t high_ = 0;
};

/// Independent watchdog: LSI 32 kHz / 4, reload kReload → ~kTimeoutMs. Once started it cannot be
/// stopped (hardware). QEMU: stub (writes ignored).
class Watchdog {
 public:
  static constexpr std::uint32_t kLsiHz = 32'000;
  static constexpr std::uint32_t kPrescaler = 4;  // PR = 0
  static constexpr std::uint32_t kTimeoutMs = 50;
  static constexpr std::uint32_t kReload = kLsiHz / kPrescaler * kTimeoutMs / 1000;  // 400
  static_assert(kReload >= 1 && kReload <= 0xfff, "IWDG_RLR is 12 bits");
  void start();
  void kick();
};

/// Jump into the ST system-memory DFU bootloader (0x1FFF0000, AN2606): enter() writes a magic word
/// into a .noinit RAM word and resets; the reset handler path calls checkAndJump() before clocks
/// are touched, which clears the word and jumps (MSP and reset vector from system memory).
class SystemBootloader {
 public:
  static constexpr std::uint32_t kMagic = 0xb007'10adu;
  [[noreturn]] void enter();
  /// Call first thing in main(). Returns only when no bootloader entry was requested.
  static void checkAndJump();
  /// The magic word (for tests).
  static volatile std::uint32_t& magicWord();
};

/// The scan engine. Silicon path (CaptureMode::kDma): TIM3 runs at the row period (kRowPeriodTicks
/// at 84 MHz); its CC1 at the settling offset triggers ADC1 (EXTSEL TIM3_CC1) for a 16-conversion
/// scan sequence in column_order; DMA2 Stream0 (channel 0) moves the 16 results; its transfer-
/// complete interrupt only acknowledges, timestamps, drives the next row (one BSRR write) and hands
/// the row to the sink. The regular sequence holds 16 conversions, so a requested discard
/// conversion is realised as an equal extra settling time (the budget in timing_plan.hpp counts it).
///
/// QEMU path (CaptureMode::kSoftware): QEMU models TIM3 and ADC1 but not DMA, so the TIM3 update
/// interrupt starts the 16 conversions by SWSTART and reads DR after a bounded EOC wait. It runs
/// the same row order, row drive and sink path; it exists so the real image can be exercised on
/// the model and costs ~16 polled conversions of CPU per row, so it is not the silicon mode.
class ScanEngine {
 public:
  enum class CaptureMode : std::uint8_t { kDma, kSoftware };
  static constexpr int kRows = 16;
  static constexpr int kCols = 16;

  /// Same contract as hal::ScanSink::onRowCaptured (interrupt context).
  class Sink {
   public:
    virtual void onRowCaptured(int row, const std::uint16_t* columns, std::uint64_t t_us) = 0;

   protected:
    ~Sink() = default;
  };

  struct Timing {
    std::uint32_t frame_period_us = 526;
    std::uint16_t row_settle_us = 8;
    std::uint8_t discard_conversions = 1;
    std::uint8_t column_order[kCols] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
    std::uint8_t row_order[kRows] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
  };

  ScanEngine(const UsClock& clock, CaptureMode mode) : clock_(clock), mode_(mode) {}
  /// kInvalidArgument for orders that are not permutations, kOutOfRange when settling plus the
  /// conversions do not fit the row period (or the period does not fit the 16-bit timer).
  [[nodiscard]] Status start(const Timing& timing, Sink& sink);
  void stop();

  /// Interrupt entry points (called from the vector table's handlers).
  void onDmaComplete();
  void onTimerUpdate();

  [[nodiscard]] std::uint32_t rowsCaptured() const { return rows_captured_; }
  [[nodiscard]] std::uint32_t conversionTimeouts() const { return conversion_timeouts_; }

  /// ADC1 channel of column c: IN0..IN15 (PA0–7, PB0–1, PC0–5).
  static constexpr std::uint8_t kColumnChannel[kCols] = {0, 1, 2,  3,  4,  5,  6,  7,
                                                         8, 9, 10, 11, 12, 13, 14, 15};
  /// Row drive: PD0..PD15 (push-pull, one row high at a time).
  static constexpr unsigned kRowPort = 3;  // GPIOD

 private:
  void driveRow(int row);
  void finishRow(std::uint64_t t_us);

  const UsClock& clock_;
  CaptureMode mode_;
  Sink* sink_ = nullptr;
  Timing timing_{};
  int position_ = 0;  // index into row_order of the row being captured
  std::uint64_t row_start_us_ = 0;
  volatile std::uint32_t rows_captured_ = 0;
  volatile std::uint32_t conversion_timeouts_ = 0;
  alignas(4) std::uint16_t dma_buffer_[kCols]{};
  std::uint16_t columns_[kCols]{};
};

/// Bounded iterations of a polled EOC wait (one conversion is 216 core cycles on silicon; QEMU's
/// ADC never sets EOC, so there every conversion ends by this bound and is counted).
inline constexpr std::uint32_t kAdcEocTimeoutIterations = 256;

}  // namespace selftouch::board
