// BM_CompositeStep: one control cycle of SelfTouchController in the tracking phase with the palm
// moving — forward kinematics of both arms, the palm trajectory + its DLS, the composite law
// (tactile PI, orientation Eq. 5, feed-forward Eq. 4, superposition in pc, Ad to g) and the finger's
// DLS. Runs with Eigen's malloc check armed (an allocation would abort; tests/control proves zero
// allocations with a counting operator new as well). Bar (DESIGN.md §6): ≤ 50 µs, aim 10 µs.
#include <benchmark/benchmark.h>

#include <numbers>

#include "selftouch/control/controller.hpp"

namespace {

using namespace selftouch::control;

void BM_CompositeStep(benchmark::State& bs) {
  ControlSetup setup;
  setup.X_pe_s = Eigen::Translation3d(0, 0, 0.01) * Eigen::Isometry3d::Identity();
  setup.X_fe_fc =
      Eigen::Translation3d(0, 0, 0.15) * Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX());
  setup.X_pb_fb =
      Eigen::Translation3d(1.45, 0, 0) * Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitZ());
  setup.q_rest_palm_rad << 0.1, 0.9, 0.0, -1.3, 0.0, 0.8, 0.0;
  setup.q_rest_finger_rad << -0.1, 0.9, 0.1, -1.3, 0.1, 0.8, 0.0;
  ControllerConfig config;
  config.variant = Variant::kComposite;
  config.approach_settle_s = 0.02;
  config.track_settle_s = 0.0;
  config.gains.ki_cop_per_s2 = 6.0;
  config.gains.ki_force_m_per_Ns2 = 0.02;
  Plan plan;
  plan.track = true;
  plan.trajectory.addRoundTrip(MotionAxis::kTx, 0.05, 0.01, 0.5);
  SelfTouchController controller(setup, config, plan);
  State s;
  s.palm.q_msr_rad = s.palm.q_cmd_rad = setup.q_rest_palm_rad;
  s.finger.q_msr_rad = s.finger.q_cmd_rad = setup.q_rest_finger_rad;
  s.tactile.contact = true;
  s.tactile.force_N = 0.97;
  s.tactile.p_s_cop_m = {0.0003, -0.0002};
  Command cmd;
  for (int i = 0; i < 600 && !(cmd.phase == Phase::kTrack && cmd.palm_moving); ++i) {  // into tracking
    cmd = controller.step(s, Duration(0.004));
    s.time_s += 0.004;
  }
  if (!(cmd.phase == Phase::kTrack && cmd.palm_moving)) {
    bs.SkipWithError("controller did not reach the tracking phase");
    return;
  }
  Eigen::internal::set_is_malloc_allowed(false);
  for (auto _ : bs) {
    cmd = controller.step(s, Duration(0.004));
    benchmark::DoNotOptimize(cmd);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  bs.counters["palm_moving"] = cmd.palm_moving ? 1 : 0;
}
BENCHMARK(BM_CompositeStep);

}  // namespace
