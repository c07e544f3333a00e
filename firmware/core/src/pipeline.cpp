#include "selftouch/fw/pipeline.hpp"

#include "selftouch/fw/cop_correction.hpp"

namespace selftouch::fw {

void Pipeline::configure(const PipelineConfig& config) {
  config_ = config;
  baseline_.configure(config.baseline);
}

void Pipeline::condition(const geometry::TaxelFrame& raw) {
  const bool inverted = config_.inverted;
  for (int i = 0; i < geometry::kTaxels; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::uint32_t r = raw[k] > geometry::kAdcMax ? geometry::kAdcMax : raw[k];
    v_[k] = static_cast<std::uint16_t>(inverted ? geometry::kAdcMax - r : r);
  }
  for (int i = 0; i < geometry::kTaxels; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::uint32_t v = v_[k];
    if (v >= geometry::kAdcMax) {  // ADC at its rail: the reading is out of range
      cal_[k] = geometry::kAdcMax;
      continue;
    }
    const std::int32_t b = static_cast<std::int32_t>((baseline_.q16(i) + 0x8000u) >> 16);
    std::int32_t d = static_cast<std::int32_t>(v) - b;
    if (d < 0) d = 0;
    std::int32_t e = ((d - calibration_.offset[k]) * calibration_.gain_q12[k] + 2048) >> 12;
    if (e < 0) e = 0;
    if (e > geometry::kAdcMax) e = geometry::kAdcMax;
    const std::int32_t j = e >> kLutStepShift;
    const std::int32_t f = e & ((1 << kLutStepShift) - 1);
    const std::int32_t l0 = calibration_.lut[static_cast<std::size_t>(j)];
    const std::int32_t l1 = calibration_.lut[static_cast<std::size_t>(j + 1)];
    std::int32_t q = l0 + (((l1 - l0) * f + (1 << (kLutStepShift - 1))) >> kLutStepShift);
    if (q < 0) q = 0;
    if (q >= geometry::kAdcMax) q = geometry::kAdcMax;  // beyond the calibrated range: saturated
    cal_[k] = static_cast<std::uint16_t>(q);
  }
}

void Pipeline::process(const geometry::TaxelFrame& raw, PipelineOutput& out) {
  condition(raw);
  baseline_.update(v_, last_contact_);
  out.baseline_valid = baseline_.valid() && !baseline_.taring();
  if (!out.baseline_valid) {
    out.features = {};
    out.uncorrected = {};
    last_contact_ = false;
    return;
  }
  features::KernelConfig kc;
  kc.threshold = config_.threshold;
  out.uncorrected = features::computeFeatures(cal_, kc);
  out.features = out.uncorrected;
  if (config_.cop_correction) applyCopCorrection(calibration_, out.features);
  last_contact_ = out.uncorrected.hasContact();
}

}  // namespace selftouch::fw
