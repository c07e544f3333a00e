// Frame simulator, firmware pipeline and the whole FIL step, host speed (frames/s = items/s).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>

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

// One FilRig::step() with a probe in contact: render + 16 scan interrupts + Device::poll() (pipeline,
// kernel, COP correction, USB/CAN encoding) + host-side USB and CAN decoding. Calibrated sensor,
// power-on tare done first; the probe slides ±10 mm about the pad centre at 1 N. The `contact`
// counter is the fraction of steps whose decoded feature frame reports contact (must be 1).
void BM_FilRigStep(benchmark::State& state) {
  FrameSimulator calibration_sensor{SensorParams{}};
  FilRigConfig c;
  c.calibration = calibrate(calibration_sensor, fw::PipelineConfig{});
  FilRig rig(c);
  for (int i = 0; i < 64; ++i) rig.stepNoContact();
  Probe p{0.0, 1.0, 1.0, 1.0};
  double phase = 0.0;
  std::int64_t contact = 0;
  for (auto _ : state) {
    phase += 1e-3;
    p.x_mm = 10.0 * std::sin(phase);
    rig.step(p);
    if (rig.host().features && rig.host().features->hasContact()) ++contact;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["contact"] =
      benchmark::Counter(static_cast<double>(contact), benchmark::Counter::kAvgIterations);
  if (contact != static_cast<std::int64_t>(state.iterations())) state.SkipWithError("probe lost contact");
}
BENCHMARK(BM_FilRigStep);

}  // namespace
}  // namespace selftouch::fwsim
