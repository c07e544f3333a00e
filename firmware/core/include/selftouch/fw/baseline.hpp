// Per-taxel baseline: tare on command, drift tracking while there is no contact, bounded slew, and
// common-mode drift compensation during contact.
//
// Format: b_i is Q12.16 (counts · 65536). Tracking (frames without contact, after a hold-off since
// the last contact): b += clamp((v·65536 − b) >> track_shift, ±max_slew_q16). The slew bound makes
// tracking harmless even if a light contact goes undetected: at the default 256 (1/256 count per
// frame, ≈ 7.4 counts/s at 1.9 kHz) a held contact is never "learnt" into the baseline while it is
// detected, and is eroded at most that fast while it is not.
// During contact (update with the loaded rows and columns): a taxel is quiet when neither its row
// nor its column is within `guard_taxels` of a row or column holding a taxel above the threshold.
// (Rows and columns, not just a neighbourhood: the resistive matrix ghosts a contact's signal along
// its rows and columns, which must not be learnt into the common mode.) Quiet taxels keep tracking
// as above; all the others never learn their own value, they follow the MEAN tracking step of the
// quiet taxels (the common-mode drift of the array: temperature, foam creep). A contact held for minutes
// thus keeps its pressure and COP while the array drifts underneath it, and is still never erased
// (the quiet taxels carry no load). Needs at least `min_quiet_taxels` quiet taxels, else no
// taxel moves.
// Tare: the next `frames` frames are averaged (power of two, ≤ 256) and replace the baseline.
// Contexts: main loop only. No heap.
#pragma once

#include <array>
#include <cstdint>

#include "selftouch/geometry/taxel.hpp"

namespace selftouch::fw {

struct BaselineConfig {
  std::uint8_t track_shift = 9;        // EMA time constant 2^9 frames (≈ 0.27 s at 1.9 kHz)
  std::int32_t max_slew_q16 = 256;     // per frame, Q16 counts
  std::uint16_t holdoff_frames = 380;  // no tracking until 200 ms after the last contact
  std::uint8_t tare_frames_log2 = 5;   // 32 frames averaged per tare
  bool track_during_contact = true;    // common-mode compensation (above); false: freeze in contact
  std::uint8_t guard_taxels = 2;       // ring around the loaded taxels that is not tracked (10 mm)
  std::uint16_t min_quiet_taxels = 32;
};

/// Rows and columns that hold a loaded taxel (bit r / bit c), widened by the guard.
struct LoadedLines {
  std::uint16_t rows = 0;
  std::uint16_t cols = 0;
  [[nodiscard]] bool quiet(int r, int c) const { return ((rows >> r) & 1u) == 0 && ((cols >> c) & 1u) == 0; }
};

/// The rows and columns of `calibrated` with a taxel above `threshold`, each widened by `guard`
/// lines on both sides. Returns whether any taxel was above the threshold.
bool loadedLines(const geometry::TaxelFrame& calibrated, std::uint16_t threshold, int guard,
                 LoadedLines& out);

class Baseline {
 public:
  void configure(const BaselineConfig& config) { config_ = config; }
  [[nodiscard]] const BaselineConfig& config() const { return config_; }

  /// Starts a tare: the next 2^tare_frames_log2 frames become the new baseline.
  void requestTare();
  [[nodiscard]] bool taring() const { return tare_remaining_ != 0; }
  /// True once a tare has completed (before that the pipeline reports no contact).
  [[nodiscard]] bool valid() const { return valid_; }

  /// Feeds one polarity-corrected frame. `contact` is whether the previous frame had contact; every
  /// taxel counts as loaded (no tracking at all during contact).
  void update(const geometry::TaxelFrame& v, bool contact);
  /// During contact with the loaded lines (see loadedLines): quiet taxels track and the others follow
  /// their common-mode drift (if track_during_contact; else as update(v, true)).
  void update(const geometry::TaxelFrame& v, const LoadedLines& loaded);

  /// Baseline of taxel i in Q12.16.
  [[nodiscard]] std::uint32_t q16(int i) const { return b_q16_[static_cast<std::size_t>(i)]; }
  /// Rounded baseline of taxel i in counts.
  [[nodiscard]] std::uint16_t counts(int i) const {
    return static_cast<std::uint16_t>((b_q16_[static_cast<std::size_t>(i)] + 0x8000u) >> 16);
  }
  void setQ16(int i, std::uint32_t value) {
    b_q16_[static_cast<std::size_t>(i)] = value;
    ++generation_;
  }
  /// Changes whenever the baseline changes (tare completed, a tracking step, setQ16): consumers
  /// cache values derived from it.
  [[nodiscard]] std::uint32_t generation() const { return generation_; }
  [[nodiscard]] std::uint32_t trackedFrames() const { return tracked_frames_; }
  /// Frames with contact during which the common-mode drift was applied to the loaded taxels.
  [[nodiscard]] std::uint32_t compensatedFrames() const { return compensated_frames_; }

 private:
  /// Accumulates a tare in progress; true while taring (the frame is consumed).
  bool finishTare(const geometry::TaxelFrame& v);

  BaselineConfig config_{};
  std::array<std::uint32_t, geometry::kTaxels> b_q16_{};
  std::array<std::uint32_t, geometry::kTaxels> tare_sum_{};
  std::uint16_t tare_remaining_ = 0;
  std::uint16_t since_contact_ = 0;
  std::uint32_t tracked_frames_ = 0;
  std::uint32_t compensated_frames_ = 0;
  std::int32_t common_remainder_ = 0;  // of the common-mode mean, Q16 × quiet taxels (< quiet)
  std::uint32_t generation_ = 0;
  bool valid_ = false;
};

}  // namespace selftouch::fw
