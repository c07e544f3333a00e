// Persisted sensor calibration and the fixed-point formats of the per-frame pipeline.
//
// Stages (docs/firmware.md, "Pipeline"), per taxel i, all integer:
//   v   = inverted ? 4095 − raw : raw                          polarity, counts 0..4095
//   d   = v − round(b_i)                                       baseline b_i in Q12.16 (fw::Baseline), signed
//   e   = clamp(((d − offset[i]) · gain_q12[i] + 2048) >> 12, 0, 4095)
//                                                              per-taxel offset (counts) and gain (Q4.12),
//                                                              wire::CalibrationEntry semantics
//   q   = lut(e)                                               response linearisation, 65 knots, step 64,
//                                                              expanded to a 4096-entry table when set
//   out = v ≥ 4095 or q ≥ 4095 ? 4095 (saturated) : q         calibrated pressure counts (kPressureUnitPa)
// then the feature kernel (threshold, regions, Eq. 1) and the sub-taxel COP correction
// (fw::CopCorrection, tables below).
#pragma once

#include <array>
#include <cstdint>

#include "selftouch/geometry/taxel.hpp"

namespace selftouch::fw {

/// One calibrated count is this many pascal of mean electrode pressure (when the LUT was built by
/// the documented calibration procedure). 4094 counts ≈ 409 kPa.
inline constexpr std::uint32_t kPressureUnitPa = 100;

inline constexpr int kLutKnots = 65;             // linearisation LUT knots at e = 0, 64, …, 4096
inline constexpr int kLutStepShift = 6;          // 64 counts between knots
inline constexpr int kCorrPhaseBins = 32;        // COP correction: bins across one pitch (periodic)
inline constexpr int kCorrPressureBins = 4;      // COP correction: pressure bins, a factor 4 apart
inline constexpr int kCorrPressureLog2Base = 5;  // first pressure bin centre: p = 2^5 counts
inline constexpr int kCorrPressureLog2Step = 2;  // next bins: 2^7, 2^9, 2^11
inline constexpr std::int16_t kMaxCopCorrectionUm = 5000;
inline constexpr std::uint16_t kGainOne = 1u << 12;  // Q4.12

struct Calibration {
  std::array<std::uint16_t, geometry::kTaxels> gain_q12{};  // per-taxel gain, Q4.12 (1.0 = 4096)
  std::array<std::int16_t, geometry::kTaxels> offset{};     // per-taxel offset, counts, before the gain
  std::array<std::uint16_t, kLutKnots> lut{};               // e → calibrated counts at e = 64·k
  /// Correction tables must stay within ±kMaxCopCorrectionUm (checked when loaded).
  /// COP correction added to the kernel's centroid, µm, by [pressure bin][phase bin]; phase bin j is
  /// at offset (j/32 − 1/2)·pitch from the nearest taxel centre. All zero = no correction.
  std::int16_t cop_corr_x_um[kCorrPressureBins][kCorrPhaseBins]{};
  std::int16_t cop_corr_y_um[kCorrPressureBins][kCorrPhaseBins]{};
  std::uint16_t threshold_at_calibration = 0;  // the kernel threshold the COP tables were fitted for

  /// Identity: gain 1, offset 0, LUT e → e. No COP correction.
  static constexpr Calibration identity() {
    Calibration c{};
    for (auto& g : c.gain_q12) g = kGainOne;
    for (int k = 0; k < kLutKnots; ++k)
      c.lut[static_cast<std::size_t>(k)] = static_cast<std::uint16_t>(k << kLutStepShift);
    return c;
  }
  constexpr bool operator==(const Calibration&) const = default;
};

}  // namespace selftouch::fw
