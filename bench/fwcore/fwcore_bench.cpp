// Frame simulator, firmware pipeline and the whole FIL step, host speed (frames/s = items/s).
#include <benchmark/benchmark.h>

#include <cmath>

#include "selftouch/fw/pipeline.hpp"
#include "selftouch/fwsim/calibrator.hpp"
#include "selftouch/fwsim/fil_rig.hpp"

namespace selftouch::fwsim {
namespace {

void BM_FrameSimulatorOneProbe(benchmark::State& state) {
  FrameSimulator sim;
  geometry::TaxelFrame raw;
  Probe p{1.3, -2.1, 1.0, 1.0};
  double t = 0;
  for (auto _ : state) {
    p.x_mm += 1e-4;
    sim.render(std::span<const Probe>(&p, 1), t, raw);
    t += 526e-6;
    benchmark::DoNotOptimize(raw.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FrameSimulatorOneProbe);

void BM_FirmwarePipeline(benchmark::State& state) {
  FrameSimulator sim;
  fw::Pipeline pipe;
  pipe.setCalibration(calibrate(sim, fw::PipelineConfig{}));
  pipe.requestTare();
  geometry::TaxelFrame raw;
  fw::PipelineOutput out;
  for (int i = 0; i < 32; ++i) {
    sim.render({}, 0, raw);
    pipe.process(raw, out);
  }
  const Probe p{1.3, -2.1, 1.0, 1.0};
  sim.render(std::span<const Probe>(&p, 1), 0, raw);
  for (auto _ : state) {
    pipe.process(raw, out);
    benchmark::DoNotOptimize(out);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FirmwarePipeline);

void BM_FilRigStep(benchmark::State& state) {
  FilRigConfig c;
  FilRig rig(c);
  Probe p{1.3, -2.1, 1.0, 1.0};
  for (auto _ : state) {
    p.x_mm = std::fmod(p.x_mm + 1e-3, 20.0);
    rig.step(p);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FilRigStep);

}  // namespace
}  // namespace selftouch::fwsim
