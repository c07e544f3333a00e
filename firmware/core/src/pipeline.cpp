#include "selftouch/fw/pipeline.hpp"

#include "selftouch/fw/cop_correction.hpp"

namespace selftouch::fw {

void Pipeline::configure(const PipelineConfig& config) {
  config_ = config;
  baseline_.configure(config.baseline);
}

void Pipeline::setCalibration(const Calibration& calibration) {
  calibration_ = calibration;
  for (std::int32_t e = 0; e <= geometry::kAdcMax; ++e) {
    const std::int32_t j = e >> kLutStepShift;
    const std::int32_t f = e & ((1 << kLutStepShift) - 1);
    const std::int32_t l0 = calibration_.lut[static_cast<std::size_t>(j)];
    const std::int32_t l1 = calibration_.lut[static_cast<std::size_t>(j + 1)];
    std::int32_t q = l0 + (((l1 - l0) * f + (1 << (kLutStepShift - 1))) >> kLutStepShift);
    if (q < 0) q = 0;
    if (q >= geometry::kAdcMax) q = geometry::kAdcMax;  // beyond the calibrated range: saturated
    lut_full_[static_cast<std::size_t>(e)] = static_cast<std::uint16_t>(q);
  }
  subtrahend_generation_ = ~baseline_.generation();  // force a rebuild
}

void Pipeline::rebuildSubtrahend() {
  for (int i = 0; i < geometry::kTaxels; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::int32_t b = static_cast<std::int32_t>((baseline_.q16(i) + 0x8000u) >> 16);
    subtrahend_[k] = b + calibration_.offset[k];
  }
  subtrahend_generation_ = baseline_.generation();
}

namespace {

// The per-taxel hot loop, specialised on the polarity so the branch is not inside it.
template <bool kInverted>
void conditionLoop(const geometry::TaxelFrame& raw, geometry::TaxelFrame& v_out, geometry::TaxelFrame& cal,
                   const std::int32_t* sub, const std::uint16_t* gain, const std::uint16_t* lut) {
  for (std::size_t k = 0; k < raw.size(); ++k) {
    std::int32_t r = raw[k];
    if (r > geometry::kAdcMax) r = geometry::kAdcMax;
    const std::int32_t v = kInverted ? geometry::kAdcMax - r : r;
    v_out[k] = static_cast<std::uint16_t>(v);
    // ((v − b − offset)·gain + 2048) >> 12 clamped to 0..4095. A negative difference gives 0 for
    // any gain ≥ 0, so it is clamped first and the product is done unsigned (no overflow for any
    // int16 offset and u16 gain: ≤ 36863 · 65535 < 2^32).
    std::int32_t x = v - sub[k];
    if (x < 0) x = 0;
    std::uint32_t e = (static_cast<std::uint32_t>(x) * gain[k] + 2048u) >> 12;
    if (e > geometry::kAdcMax) e = geometry::kAdcMax;
    // ADC at its rail: the reading is out of range, whatever the calibration says.
    cal[k] = v >= geometry::kAdcMax ? geometry::kAdcMax : lut[e];
  }
}

}  // namespace

void Pipeline::condition(const geometry::TaxelFrame& raw) {
  if (subtrahend_generation_ != baseline_.generation()) rebuildSubtrahend();
  if (config_.inverted) {
    conditionLoop<true>(raw, v_, cal_, subtrahend_.data(), calibration_.gain_q12.data(), lut_full_.data());
  } else {
    conditionLoop<false>(raw, v_, cal_, subtrahend_.data(), calibration_.gain_q12.data(), lut_full_.data());
  }
}

void Pipeline::process(const geometry::TaxelFrame& raw, PipelineOutput& out) {
  condition(raw);
  LoadedLines loaded;
  if (last_contact_ && loadedLines(cal_, config_.threshold, config_.baseline.guard_taxels, loaded)) {
    baseline_.update(v_, loaded);  // contact: common-mode drift compensation
  } else {
    baseline_.update(v_, last_contact_);
  }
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
