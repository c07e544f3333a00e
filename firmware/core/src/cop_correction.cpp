#include "selftouch/fw/cop_correction.hpp"

#include "selftouch/geometry/taxel.hpp"

namespace selftouch::fw {

std::int32_t log2Q8(std::uint32_t p) {
  if (p == 0) return 0;
  std::int32_t msb = 31 - __builtin_clz(p);
  // Mantissa bits below the MSB, scaled to 8 bits: linear between powers of two.
  const std::uint32_t frac = msb >= 8 ? (p >> (msb - 8)) & 0xFFu : (p << (8 - msb)) & 0xFFu;
  return (msb << 8) + static_cast<std::int32_t>(frac);
}

std::int32_t phaseQ8(std::int32_t coord_um) {
  // Offset from the lower edge of the cell grid (half a pitch below taxel 0's centre), made
  // positive with a whole number of pitches so that the modulo is well defined for any input.
  constexpr std::int32_t kPitch = geometry::kPitchUm;
  constexpr std::int32_t kOrigin = 64 * kPitch - geometry::kCols * kPitch / 2;  // 8 cells margin
  std::int32_t u = coord_um + kOrigin;
  if (u < 0) u = 0;
  u %= kPitch;  // 0..4999: position within the cell, 0 = cell edge
  // bins_q8 = u · 32 · 256 / 5000, exact (one hardware divide on the Cortex-M4).
  return static_cast<std::int32_t>((static_cast<std::uint32_t>(u) << 13) /
                                   static_cast<std::uint32_t>(kPitch));
}

std::int32_t copCorrectionUm(const std::int16_t (&table)[kCorrPressureBins][kCorrPhaseBins],
                             std::int32_t coord_um, std::uint32_t pressure) {
  const std::int32_t ph = phaseQ8(coord_um);
  const std::int32_t j0 = (ph >> 8) & (kCorrPhaseBins - 1);
  const std::int32_t j1 = (j0 + 1) & (kCorrPhaseBins - 1);
  const std::int32_t fj = ph & 0xFF;
  // Pressure position in bins (Q8), clamped to the table.
  std::int32_t pb = (log2Q8(pressure) - (kCorrPressureLog2Base << 8)) / kCorrPressureLog2Step;
  if (pb < 0) pb = 0;
  constexpr std::int32_t kMaxPb = (kCorrPressureBins - 1) << 8;
  if (pb > kMaxPb) pb = kMaxPb;
  const std::int32_t b0 = pb >> 8;
  const std::int32_t b1 = b0 + 1 < kCorrPressureBins ? b0 + 1 : b0;
  const std::int32_t fb = pb & 0xFF;
  const auto at = [&](std::int32_t b, std::int32_t j) { return static_cast<std::int32_t>(table[b][j]); };
  const std::int32_t lo = at(b0, j0) * (256 - fj) + at(b0, j1) * fj;  // Q8
  const std::int32_t hi = at(b1, j0) * (256 - fj) + at(b1, j1) * fj;
  const std::int32_t v = lo * (256 - fb) + hi * fb;  // Q16
  return (v + (1 << 15)) >> 16;
}

void applyCopCorrection(const Calibration& calibration, features::ContactFeatures& f) {
  if (!f.hasContact()) return;
  f.cop_x_um += copCorrectionUm(calibration.cop_corr_x_um, f.cop_x_um, f.pressure);
  f.cop_y_um += copCorrectionUm(calibration.cop_corr_y_um, f.cop_y_um, f.pressure);
}

}  // namespace selftouch::fw
