// Feature kernel: single-pass run-based 8-connected labelling with union-find over runs.
//
// Why runs: on a 16×16 frame most taxels are inactive, so the cost is dominated by the per-taxel
// compare. A run (maximal horizontal segment of active taxels) is accumulated in registers and
// only then attached to a region, so the union-find work is per run (≤ 8 per row), not per taxel.
// Two runs in adjacent rows are 8-connected when their column ranges, widened by one, overlap.
//
// Regions are numbered in creation order, which is row-major order of their first taxel; a merge
// always keeps the smaller number, so "the region found first in row-major order" (the tie rule)
// is simply the smallest root number.
//
// Bounds (12-bit samples, 256 taxels), checked by static_assert below:
//   Σw ≤ 256·4095 < 2^20;  Σw·c, Σw·r ≤ 15·Σw < 2^24 (c, r taxel indices, not µm);
//   COP division: 2·Σw·c = k·Σw + rem, rem < Σw, and 2500·rem + Σw/2 < 2^32 (unsigned).
#include "selftouch/features/kernel.hpp"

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

template <typename Acc>
struct Region {
  Acc sum_w;
  Acc sum_wc;  // Σ w·column index
  Acc sum_wr;  // Σ w·row index
  std::uint16_t peak;
  std::uint16_t area;
  std::uint8_t edge;
};

struct Run {
  std::uint8_t start;
  std::uint8_t end;  // inclusive
  std::uint8_t label;
};

template <typename Acc>
struct Labelling {
  Region<Acc> regions[kMaxRegionsCreated];
  std::uint8_t parent[kMaxRegionsCreated];
  int created = 0;
  int merges = 0;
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

/// Labels the frame; returns the number of regions and the tracked root (or −1).
template <typename Acc>
inline int label(const std::uint16_t* frame, std::uint32_t threshold, Labelling<Acc>& lab, int& tracked) {
  Run runs_a[kMaxRunsPerRow];
  Run runs_b[kMaxRunsPerRow];
  Run* prev = runs_a;
  Run* cur = runs_b;
  int n_prev = 0;
  Region<Acc>* regions = lab.regions;
  std::uint8_t* parent = lab.parent;
  int created = 0;
  int merges = 0;

  for (int r = 0; r < kRows; ++r) {
    const std::uint16_t* row = frame + r * kCols;
    const std::uint8_t row_edge = (r == 0 || r == kRows - 1) ? 1 : 0;
    int n_cur = 0;
    int j = 0;  // first previous-row run that may still overlap
    int c = 0;
    while (c < kCols) {
      if (row[c] <= threshold) {
        ++c;
        continue;
      }
      // An active run starts at c: accumulate it in registers.
      const int start = c;
      Acc sw = 0;
      Acc swc = 0;
      std::uint32_t peak = 0;
      do {
        std::uint32_t v = row[c];
        if (v > kAdcMax) v = kAdcMax;
        if (v > peak) peak = v;
        const Acc w = weightOf<Acc>(v, threshold);
        sw += w;
        swc += w * static_cast<Acc>(c);
        ++c;
      } while (c < kCols && row[c] > threshold);
      const int end = c - 1;

      // Attach to the regions of overlapping runs of the previous row (columns start−1..end+1).
      while (j < n_prev && prev[j].end + 1 < start) ++j;
      int lbl = -1;
      for (int k = j; k < n_prev && prev[k].start <= end + 1; ++k) {
        const std::uint8_t root = findRoot(parent, prev[k].label);
        if (lbl < 0) {
          lbl = root;
        } else if (root != lbl) {
          // Merge the larger-numbered root into the smaller one.
          const int keep = root < lbl ? root : lbl;
          const int gone = root < lbl ? lbl : root;
          Region<Acc>& a = regions[keep];
          const Region<Acc>& b = regions[gone];
          a.sum_w += b.sum_w;
          a.sum_wc += b.sum_wc;
          a.sum_wr += b.sum_wr;
          if (b.peak > a.peak) a.peak = b.peak;
          a.area = static_cast<std::uint16_t>(a.area + b.area);
          a.edge |= b.edge;
          parent[gone] = static_cast<std::uint8_t>(keep);
          lbl = keep;
          ++merges;
        }
      }
      const std::uint8_t run_edge =
          static_cast<std::uint8_t>(row_edge | (start == 0 ? 1 : 0) | (end == kCols - 1 ? 1 : 0));
      if (lbl < 0) {
        lbl = created++;
        parent[lbl] = static_cast<std::uint8_t>(lbl);
        Region<Acc>& g = regions[lbl];
        g.sum_w = sw;
        g.sum_wc = swc;
        g.sum_wr = sw * static_cast<Acc>(r);
        g.peak = static_cast<std::uint16_t>(peak);
        g.area = static_cast<std::uint16_t>(end - start + 1);
        g.edge = run_edge;
      } else {
        Region<Acc>& g = regions[lbl];
        g.sum_w += sw;
        g.sum_wc += swc;
        g.sum_wr += sw * static_cast<Acc>(r);
        if (peak > g.peak) g.peak = static_cast<std::uint16_t>(peak);
        g.area = static_cast<std::uint16_t>(g.area + (end - start + 1));
        g.edge |= run_edge;
      }
      cur[n_cur++] = Run{static_cast<std::uint8_t>(start), static_cast<std::uint8_t>(end),
                         static_cast<std::uint8_t>(lbl)};
    }
    Run* t = prev;
    prev = cur;
    cur = t;
    n_prev = n_cur;
  }

  // Tracked region: largest Σw; strict '>' keeps the first (smallest root) on ties.
  tracked = -1;
  Acc best = 0;
  for (int i = 0; i < created; ++i) {
    if (parent[i] == i && (tracked < 0 || regions[i].sum_w > best)) {
      tracked = i;
      best = regions[i].sum_w;
    }
  }
  lab.created = created;
  lab.merges = merges;
  return created - merges;
}

template <typename Acc>
inline std::uint8_t flagsOf(const Region<Acc>& g, int count) {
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
  int tracked = -1;
  const int count = label(calibrated.data(), config.threshold, lab, tracked);
  if (tracked < 0) return out;
  const Region<std::uint32_t>& g = lab.regions[tracked];
  out.pressure = g.sum_w;
  out.cop_x_um = centroidUm(g.sum_wc, g.sum_w, kCols);
  out.cop_y_um = centroidUm(g.sum_wr, g.sum_w, kRows);
  out.peak = g.peak;
  out.area = g.area;
  out.region_count = static_cast<std::uint8_t>(count);
  out.flags = flagsOf(g, count);
  return out;
}

FloatFeatures computeFeaturesFloat(const geometry::TaxelFrame& calibrated, const KernelConfig& config) {
  FloatFeatures out{};
  if (config.threshold >= kAdcMax) return out;
  Labelling<float> lab;
  int tracked = -1;
  const int count = label(calibrated.data(), config.threshold, lab, tracked);
  if (tracked < 0) return out;
  const Region<float>& g = lab.regions[tracked];
  constexpr float kPitch = static_cast<float>(geometry::kPitchUm);
  constexpr float kOffsetX = 0.5f * static_cast<float>(kCols - 1);
  constexpr float kOffsetY = 0.5f * static_cast<float>(kRows - 1);
  out.pressure = g.sum_w;
  out.cop_x_um = (g.sum_wc / g.sum_w - kOffsetX) * kPitch;
  out.cop_y_um = (g.sum_wr / g.sum_w - kOffsetY) * kPitch;
  out.peak = g.peak;
  out.area = g.area;
  out.region_count = static_cast<std::uint8_t>(count);
  out.flags = flagsOf(g, count);
  return out;
}

}  // namespace selftouch::features
