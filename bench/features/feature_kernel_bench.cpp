// BM_FeatureKernel: computeFeatures over a fixed mix of realistic frames (one or two Gaussian
// contacts with sensor noise, some empty frames), items = frames.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "selftouch/features/kernel.hpp"

namespace {

using selftouch::geometry::TaxelFrame;

std::vector<TaxelFrame> makeFrames() {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> pos(1.0, 14.0);
  std::normal_distribution<double> noise(0.0, 8.0);
  std::vector<TaxelFrame> frames(64);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const int contacts = static_cast<int>(i % 8 == 0 ? 0 : (i % 8 == 1 ? 2 : 1));
    std::vector<double> cx;
    std::vector<double> cy;
    for (int k = 0; k < contacts; ++k) {
      cx.push_back(pos(rng));
      cy.push_back(pos(rng));
    }
    for (int r = 0; r < 16; ++r) {
      for (int c = 0; c < 16; ++c) {
        double v = 20.0 + noise(rng);
        for (int k = 0; k < contacts; ++k) {
          const double d2 = (c - cx[static_cast<std::size_t>(k)]) * (c - cx[static_cast<std::size_t>(k)]) +
                            (r - cy[static_cast<std::size_t>(k)]) * (r - cy[static_cast<std::size_t>(k)]);
          v += 2500.0 * std::exp(-d2 / (2.0 * 1.2 * 1.2));
        }
        frames[i][static_cast<std::size_t>(r * 16 + c)] =
            static_cast<std::uint16_t>(std::lround(std::min(std::max(v, 0.0), 4095.0)));
      }
    }
  }
  return frames;
}

void BM_FeatureKernel(benchmark::State& state) {
  const std::vector<TaxelFrame> frames = makeFrames();
  const selftouch::features::KernelConfig config{40};
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(selftouch::features::computeFeatures(frames[i], config));
    i = (i + 1) % frames.size();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_FeatureKernel);

void BM_FeatureKernelFloatReference(benchmark::State& state) {
  const std::vector<TaxelFrame> frames = makeFrames();
  const selftouch::features::KernelConfig config{40};
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(selftouch::features::computeFeaturesFloat(frames[i], config));
    i = (i + 1) % frames.size();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_FeatureKernelFloatReference);

}  // namespace
