// Feature kernel: run-based 8-connected labelling with union-find over region labels.
//
// Why runs: on a 16×16 frame most taxels are inactive. Each row's activity mask is computed two
// taxels per 32-bit word without a branch per taxel (activeMask), empty rows cost ≈ 60
// instructions, and runs (maximal horizontal segments of active taxels) are peeled off the mask
// with bit tricks and summed in registers. Union-find works per run (≤ 8 per row), not per taxel.
// Two runs in adjacent rows are 8-connected when their column ranges, widened by one, overlap.
// Unions only link labels; the sums stay with the runs and a second pass over the runs adds up
// the tracked region only.
//
// Regions are numbered in creation order, which is row-major order of their first taxel; a union
// always keeps the smaller number, so "the region found first in row-major order" (the tie rule)
// is simply the smallest root number.
//
// Bounds (12-bit samples, 256 taxels), checked by static_assert below:
//   Σw ≤ 256·4095 < 2^20;  Σw·c, Σw·r ≤ 15·Σw < 2^24 (c, r taxel indices, not µm);
//   COP division: 2·Σw·c = k·Σw + rem, rem < Σw, and 2500·rem + Σw/2 < 2^32 (unsigned).
#include "selftouch/features/kernel.hpp"

#include <array>
#include <bit>
#include <cstdint>
#include <type_traits>

#include "selftouch/fixed/fixed.hpp"

namespace selftouch::features {
namespace {

using geometry::kAdcMax;
using geometry::kCols;
using geometry::kRows;

constexpr int kMaxRunsPerRow = (kCols + 1) / 2;             // alternate active/inactive
constexpr int kMaxRegionsCreated = kRows * kMaxRunsPerRow;  // every run may start a region
constexpr std::uint32_t kMaxSumW = static_cast<std::uint32_t>(geometry::kTaxels) * kAdcMax;
static_assert(kMaxSumW < (1u << 20));
static_assert(static_cast<std::uint64_t>(kMaxSumW) * (kCols - 1) < (1u << 24));
static_assert(static_cast<std::uint64_t>(geometry::kPitchUm / 2) * kMaxSumW + kMaxSumW / 2 < (1ull << 32));
static_assert(kMaxRegionsCreated <= 255, "labels are uint8");
static_assert(geometry::kPitchUm % 2 == 0);

/// One run: a maximal horizontal segment of active taxels, with its partial sums.
template <typename Acc>
struct RunRecord {
  Acc sum_w;
  Acc sum_wc;  // Σ w·column index
  std::uint16_t peak;
  std::uint8_t row;
  std::uint8_t start;
  std::uint8_t end;  // inclusive
  std::uint8_t label;
};

/// Scratch of one labelling pass (on the stack of computeFeatures: ≈ 3 KiB).
template <typename Acc>
struct Labelling {
  RunRecord<Acc> runs[kMaxRegionsCreated];  // row-major order
  std::uint8_t parent[kMaxRegionsCreated];  // union-find over region labels, parent[i] ≤ i
  Acc total_w[kMaxRegionsCreated];          // Σw per root
  int run_count = 0;
};

/// What the kernel reports about the tracked region.
template <typename Acc>
struct Tracked {
  Acc sum_w;
  Acc sum_wc;
  Acc sum_wr;
  std::uint32_t peak;
  std::uint32_t area;
  bool edge;
};

inline std::uint8_t findRoot(const std::uint8_t* parent, std::uint8_t x) {
  while (parent[x] != x) x = parent[x];
  return x;
}

template <typename Acc>
inline Acc weightOf(std::uint32_t v, std::uint32_t threshold) {
  if constexpr (std::is_floating_point_v<Acc>) {
    return static_cast<Acc>(v) - static_cast<Acc>(threshold);  // float reference: FPU subtraction
  } else {
    return static_cast<Acc>(v - threshold);
  }
}

/// Bit k of the index → bit 2k of the value (interleaves the even/odd column masks).
constexpr std::array<std::uint16_t, 256> makeSpread() {
  std::array<std::uint16_t, 256> t{};
  for (unsigned i = 0; i < 256; ++i) {
    unsigned v = 0;
    for (unsigned k = 0; k < 8; ++k) v |= ((i >> k) & 1u) << (2 * k);
    t[i] = static_cast<std::uint16_t>(v);
  }
  return t;
}
constexpr std::array<std::uint16_t, 256> kSpread = makeSpread();

/// Bit c set ⇔ row[c] > threshold, two taxels per 32-bit word (SWAR, no per-taxel branch).
/// Per 16-bit lane: (v & 0x7fff) + (0x7fff − threshold) has bit 15 set ⇔ (v & 0x7fff) > threshold
/// (the sum is ≤ 0xfffe, so no carry crosses into the other lane); OR-ing v itself covers
/// v ≥ 0x8000. Requires threshold ≤ 0x7fff (the caller guarantees threshold < 4095).
/// `over_range` is set when a taxel of the row exceeds kAdcMax (out of contract, clamped).
inline std::uint32_t activeMask(const std::uint16_t* row, std::uint32_t lane_add, bool& over_range) {
  static_assert(std::endian::native == std::endian::little, "lane order assumes little endian");
  static_assert(kCols == 16 && kAdcMax == 0x0fff);
  std::uint32_t interleaved = 0;  // even column 2k at bit k, odd column 2k+1 at bit 16 + k
  std::uint32_t any = 0;
  for (int k = 0; k < 8; ++k) {
    std::uint32_t x;
    __builtin_memcpy(&x, row + 2 * k, sizeof x);
    any |= x;
    const std::uint32_t high = (((x & 0x7fff7fffu) + lane_add) | x) & 0x80008000u;
    interleaved |= high >> (15 - k);
  }
  over_range = (any & 0xf000f000u) != 0;
  if (interleaved == 0) return 0;
  return static_cast<std::uint32_t>(kSpread[interleaved & 0xffu]) |
         (static_cast<std::uint32_t>(kSpread[interleaved >> 16]) << 1);
}

/// Σw and Σw·c over row[start..end]; the peak is the raw maximum (clamped by the caller, as
/// max(min(v, M)) = min(max(v), M)). kClamp only for rows holding out-of-range values.
template <typename Acc, bool kClamp>
inline void accumulateRun(const std::uint16_t* row, int start, int end, std::uint32_t threshold, Acc& sw,
                          Acc& swc, std::uint32_t& peak) {
  for (int c = start; c <= end; ++c) {
    std::uint32_t v = row[c];
    if (v > peak) peak = v;
    if constexpr (kClamp) {
      if (v > kAdcMax) v = kAdcMax;
    }
    const Acc w = weightOf<Acc>(v, threshold);
    sw += w;
    swc += w * static_cast<Acc>(c);
  }
}

/// Labels the frame and sums the tracked region; returns the number of regions (0: no contact).
///
/// Pass 1 (per row): the activity mask, then per run its sums and its label from the runs of the
/// previous row it touches (a union when it touches several regions; unions only link labels,
/// no sums move). Pass 2 (per run): resolve labels to roots, Σw per root, pick the tracked root,
/// and sum only the tracked root's runs.
template <typename Acc>
inline int label(const std::uint16_t* frame, std::uint32_t threshold, Labelling<Acc>& lab,
                 Tracked<Acc>& out) {
  RunRecord<Acc>* runs = lab.runs;
  std::uint8_t* parent = lab.parent;
  int n = 0;
  int prev_begin = 0;
  int prev_end = 0;
  int created = 0;
  int merges = 0;
  const std::uint32_t lane_add = (0x7fffu - threshold) * 0x00010001u;

  for (int r = 0; r < kRows; ++r) {
    const std::uint16_t* row = frame + r * kCols;
    bool over_range = false;
    std::uint32_t mask = activeMask(row, lane_add, over_range);
    const int row_begin = n;
    int j = prev_begin;  // first previous-row run that may still overlap
    while (mask != 0) {
      // Lowest run of set bits: [start, end] (adding its lowest bit carries through the run).
      const std::uint32_t low = mask & (0u - mask);
      const std::uint32_t carried = mask + low;
      const int start = std::countr_zero(low);
      const int end = std::countr_zero(carried) - 1;
      mask &= carried;

      Acc sw = 0;
      Acc swc = 0;
      std::uint32_t peak = 0;
      if (over_range) {
        accumulateRun<Acc, true>(row, start, end, threshold, sw, swc, peak);
        if (peak > kAdcMax) peak = kAdcMax;
      } else {
        accumulateRun<Acc, false>(row, start, end, threshold, sw, swc, peak);
      }

      // Regions of the previous row's runs that touch columns start−1..end+1. (A dilated-mask
      // pre-test to skip this search for isolated runs cost more than it saved: register
      // pressure on the M4; measured with tools/fw-bench.)
      int lbl = -1;
      while (j < prev_end && runs[j].end + 1 < start) ++j;
      for (int k = j; k < prev_end && runs[k].start <= end + 1; ++k) {
        const std::uint8_t root = findRoot(parent, runs[k].label);
        if (lbl < 0) {
          lbl = root;
        } else if (root != lbl) {
          // Link the larger-numbered root under the smaller one (keeps the tie rule).
          const int keep = root < lbl ? root : lbl;
          parent[root < lbl ? lbl : root] = static_cast<std::uint8_t>(keep);
          lbl = keep;
          ++merges;
        }
      }
      if (lbl < 0) {
        lbl = created;
        parent[created] = static_cast<std::uint8_t>(created);
        ++created;
      }
      RunRecord<Acc>& run = runs[n++];
      run.sum_w = sw;
      run.sum_wc = swc;
      run.peak = static_cast<std::uint16_t>(peak);
      run.row = static_cast<std::uint8_t>(r);
      run.start = static_cast<std::uint8_t>(start);
      run.end = static_cast<std::uint8_t>(end);
      run.label = static_cast<std::uint8_t>(lbl);
    }
    prev_begin = row_begin;
    prev_end = n;
  }
  lab.run_count = n;
  if (created == 0) return 0;

  // parent[i] ≤ i, so in increasing order parent[parent[i]] is already a root.
  for (int i = 0; i < created; ++i) parent[i] = parent[parent[i]];
  const int count = created - merges;
  // Tracked region: largest Σw; strict '>' keeps the first (smallest root) on ties. With a single
  // region (the common case) there is nothing to choose.
  int tracked = 0;
  Acc best = 0;
  if (count == 1) {
    for (int i = 0; i < n; ++i) best += runs[i].sum_w;
  } else {
    Acc* total = lab.total_w;
    for (int i = 0; i < created; ++i) total[i] = 0;
    for (int i = 0; i < n; ++i) total[parent[runs[i].label]] += runs[i].sum_w;
    best = total[0];
    for (int i = 1; i < created; ++i) {
      if (parent[i] == i && total[i] > best) {
        tracked = i;
        best = total[i];
      }
    }
  }
  out = Tracked<Acc>{best, 0, 0, 0, 0, false};
  for (int i = 0; i < n; ++i) {
    const RunRecord<Acc>& run = runs[i];
    if (parent[run.label] != tracked) continue;
    out.sum_wc += run.sum_wc;
    out.sum_wr += run.sum_w * static_cast<Acc>(run.row);
    if (run.peak > out.peak) out.peak = run.peak;
    out.area += static_cast<std::uint32_t>(run.end - run.start + 1);
    out.edge = out.edge || run.row == 0 || run.row == kRows - 1 || run.start == 0 || run.end == kCols - 1;
  }
  return count;
}

template <typename Acc>
inline std::uint8_t flagsOf(const Tracked<Acc>& g, int count) {
  std::uint8_t flags = kFlagContact;
  if (g.edge) flags |= kFlagEdge;
  if (g.peak >= kAdcMax) flags |= kFlagSaturated;
  if (count > 1) flags |= kFlagMultiple;
  return flags;
}
/// round(kPitchUm · sum_wi / sum_w) − offset, with 32-bit unsigned arithmetic only (see bounds).
inline std::int32_t centroidUm(std::uint32_t sum_wi, std::uint32_t sum_w, int n) {
  constexpr std::uint32_t kHalfPitchUm = geometry::kPitchUm / 2;
  const std::uint32_t twice = 2u * sum_wi;
  const std::uint32_t k = twice / sum_w;
  const std::uint32_t rem = twice - k * sum_w;
  const std::uint32_t um_from_first =
      kHalfPitchUm * k + fixed::divRoundNearestUnsigned(kHalfPitchUm * rem, sum_w);
  // Taxel index 0 sits at −(n − 1)/2 pitches.
  return static_cast<std::int32_t>(um_from_first) - static_cast<std::int32_t>(kHalfPitchUm) * (n - 1);
}

}  // namespace

ContactFeatures computeFeatures(const geometry::TaxelFrame& calibrated, const KernelConfig& config) {
  ContactFeatures out{};
  if (config.threshold >= kAdcMax) return out;
  Labelling<std::uint32_t> lab;
  Tracked<std::uint32_t> g;
  const int count = label(calibrated.data(), config.threshold, lab, g);
  if (count == 0) return out;
  out.pressure = g.sum_w;
  out.cop_x_um = centroidUm(g.sum_wc, g.sum_w, kCols);
  out.cop_y_um = centroidUm(g.sum_wr, g.sum_w, kRows);
  out.peak = static_cast<std::uint16_t>(g.peak);
  out.area = static_cast<std::uint16_t>(g.area);
  out.region_count = static_cast<std::uint8_t>(count);
  out.flags = flagsOf(g, count);
  return out;
}

FloatFeatures computeFeaturesFloat(const geometry::TaxelFrame& calibrated, const KernelConfig& config) {
  FloatFeatures out{};
  if (config.threshold >= kAdcMax) return out;
  Labelling<float> lab;
  Tracked<float> g;
  const int count = label(calibrated.data(), config.threshold, lab, g);
  if (count == 0) return out;
  constexpr float kPitch = static_cast<float>(geometry::kPitchUm);
  constexpr float kOffsetX = 0.5f * static_cast<float>(kCols - 1);
  constexpr float kOffsetY = 0.5f * static_cast<float>(kRows - 1);
  out.pressure = g.sum_w;
  out.cop_x_um = (g.sum_wc / g.sum_w - kOffsetX) * kPitch;
  out.cop_y_um = (g.sum_wr / g.sum_w - kOffsetY) * kPitch;
  out.peak = static_cast<std::uint16_t>(g.peak);
  out.area = static_cast<std::uint16_t>(g.area);
  out.region_count = static_cast<std::uint8_t>(count);
  out.flags = flagsOf(g, count);
  return out;
}

}  // namespace selftouch::features
