// The per-frame pipeline: polarity → baseline → gain/offset → linearisation → threshold + regions +
// Eq. 1 (features::computeFeatures) → sub-taxel COP correction. Formats in calibration.hpp.
//
// Contexts: main loop only (one call per scan frame). Integer only, no heap, bounded time
// (≈ 256 · 20 instructions + the kernel on Cortex-M4). The same code runs on the host (fw_sim) and
// on the MCU, bit for bit.
#pragma once

#include <array>
#include <cstdint>

#include "selftouch/features/contact_features.hpp"
#include "selftouch/features/kernel.hpp"
#include "selftouch/fw/baseline.hpp"
#include "selftouch/fw/calibration.hpp"
#include "selftouch/geometry/taxel.hpp"

namespace selftouch::fw {

struct PipelineConfig {
  bool inverted = true;          // raw counts fall with pressure (the array's divider wiring)
  std::uint16_t threshold = 12;  // kernel noise threshold, calibrated counts (1.2 kPa)
  bool cop_correction = true;    // apply Calibration::cop_corr_* (sub-taxel correction)
  BaselineConfig baseline{};
};

struct PipelineOutput {
  features::ContactFeatures features{};     // corrected (what is streamed)
  features::ContactFeatures uncorrected{};  // the kernel's plain Eq. 1 result, for diagnostics
  bool baseline_valid = false;              // false until the first tare completed
};

class Pipeline {
 public:
  Pipeline() { setCalibration(Calibration::identity()); }

  void configure(const PipelineConfig& config);
  [[nodiscard]] const PipelineConfig& config() const { return config_; }
  void setThreshold(std::uint16_t threshold) { config_.threshold = threshold; }
  /// Adopts a calibration and expands its LUT (≈ 4096 · 6 instructions; not per frame).
  void setCalibration(const Calibration& calibration);
  [[nodiscard]] const Calibration& calibration() const { return calibration_; }

  void requestTare() { baseline_.requestTare(); }
  [[nodiscard]] const Baseline& baseline() const { return baseline_; }
  [[nodiscard]] Baseline& mutableBaseline() { return baseline_; }

  /// Processes one raw frame. Until the first tare completes, features report no contact.
  void process(const geometry::TaxelFrame& raw, PipelineOutput& out);

  /// Polarity-corrected frame of the last process() call (what the baseline tracks; raw streaming).
  [[nodiscard]] const geometry::TaxelFrame& polarityCorrected() const { return v_; }
  /// Calibrated frame of the last process() call (the kernel's input).
  [[nodiscard]] const geometry::TaxelFrame& calibrated() const { return cal_; }

  /// The conditioning stages alone (no kernel), exposed for tests and the calibration procedure.
  void condition(const geometry::TaxelFrame& raw);

 private:
  PipelineConfig config_{};
  void rebuildSubtrahend();
  Calibration calibration_;
  Baseline baseline_{};
  // Derived tables (no per-frame cost): round(b_i) + offset_i, and the LUT expanded to every e.
  std::array<std::int32_t, geometry::kTaxels> subtrahend_{};
  std::array<std::uint16_t, geometry::kAdcMax + 1> lut_full_{};
  std::uint32_t subtrahend_generation_ = 0xFFFFFFFFu;
  geometry::TaxelFrame v_{};
  geometry::TaxelFrame cal_{};
  bool last_contact_ = false;
};

}  // namespace selftouch::fw
