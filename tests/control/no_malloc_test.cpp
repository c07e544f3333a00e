// The control step allocates nothing: SelfTouchController::step runs with Eigen's malloc check
// armed (EIGEN_RUNTIME_NO_MALLOC is a public definition of selftouch::host_control) AND with the
// global operator new replaced by a counting one (tests/support), through every phase and a safe
// stop. The positive controls (NoMallocControls.*) come with selftouch::test_no_malloc.
#include <gtest/gtest.h>

#include "no_malloc_scope.hpp"
#include "selftouch/control/controller.hpp"

namespace selftouch::control {
namespace {

TEST(NoMalloc, ControlStepThroughAllPhases) {
  ControlSetup setup;
  setup.X_pe_s = Eigen::Translation3d(0, 0, 0.01) * Eigen::Isometry3d::Identity();
  setup.X_fe_fc =
      Eigen::Translation3d(0, 0, 0.15) * Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitX());
  setup.X_pb_fb =
      Eigen::Translation3d(1.45, 0, 0) * Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitZ());
  setup.q_rest_palm_rad << 0.1, 0.9, 0.0, -1.3, 0.0, 0.8, 0.0;
  setup.q_rest_finger_rad << -0.1, 0.9, 0.1, -1.3, 0.1, 0.8, 0.0;
  ControllerConfig config;
  config.approach_settle_s = 0.02;
  config.track_settle_s = 0.02;
  config.gains.ki_cop_per_s2 = 5.0;
  config.gains.ki_force_m_per_Ns2 = 0.02;
  Plan plan;
  plan.slide_count = 1;
  plan.slide_targets_m[0] = {0.001, 0.0};
  plan.track = true;
  plan.trajectory.addRoundTrip(MotionAxis::kTx, 0.002, 0.01, 0.0);
  plan.trajectory.addRoundTrip(MotionAxis::kRy, 0.01, 0.05, 0.0);
  SelfTouchController controller(setup, config, plan);
  State s;
  s.palm.q_msr_rad = s.palm.q_cmd_rad = setup.q_rest_palm_rad;
  s.finger.q_msr_rad = s.finger.q_cmd_rad = setup.q_rest_finger_rad;
  bool seen[6] = {};
  {
    test::NoMallocScope scope;
    for (int i = 0; i < 3000; ++i) {
      s.tactile.contact = i > 5;
      s.tactile.force_N = s.tactile.contact ? 1.0 : 0.0;
      s.tactile.p_s_cop_m = {0.001, 0.0};
      if (i == 2900) s.tactile.force_N = 50.0;  // safe stop
      const Command cmd = controller.step(s, Duration(0.004));
      seen[static_cast<int>(cmd.phase)] = true;
      s.time_s += 0.004;
      s.palm.q_msr_rad = s.palm.q_cmd_rad = cmd.palm_q_cmd_rad;
      s.finger.q_msr_rad = s.finger.q_cmd_rad = cmd.finger_q_cmd_rad;
    }
    EXPECT_EQ(scope.allocations(), 0);
  }
  EXPECT_TRUE(seen[static_cast<int>(Phase::kApproach)]);
  EXPECT_TRUE(seen[static_cast<int>(Phase::kSlide)]);
  EXPECT_TRUE(seen[static_cast<int>(Phase::kTrack)]);
  EXPECT_TRUE(seen[static_cast<int>(Phase::kSafeStop)] || seen[static_cast<int>(Phase::kDone)]);
}

}  // namespace
}  // namespace selftouch::control
