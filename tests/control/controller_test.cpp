// The task state machine and safety of SelfTouchController, driven with fabricated states
// (the closed loop is exercised in tests/sim).
#include "selftouch/control/controller.hpp"

#include <gtest/gtest.h>

namespace selftouch::control {
namespace {

ControlSetup testSetup() {
  ControlSetup s;
  s.X_pe_s = Eigen::Translation3d(0, 0, 0.01) * Eigen::Isometry3d::Identity();
  s.X_fe_fc =
      Eigen::Translation3d(0, 0, 0.15) * Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitX());
  s.X_pb_fb =
      Eigen::Translation3d(1.45, 0, 0) * Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitZ());
  s.q_rest_palm_rad << 0.1, 0.9, 0.0, -1.3, 0.0, 0.8, 0.0;
  s.q_rest_finger_rad << -0.1, 0.9, 0.1, -1.3, 0.1, 0.8, 0.0;
  return s;
}

struct Harness {
  ControlSetup setup = testSetup();
  ControllerConfig config;
  Plan plan;
  State state;
  Harness() {
    config.approach_settle_s = 0.02;
    config.track_settle_s = 0.02;
    plan.track = true;
    plan.trajectory.addRoundTrip(MotionAxis::kTx, 0.01, 0.01, 0.0);
    state.palm.q_msr_rad = state.palm.q_cmd_rad = setup.q_rest_palm_rad;
    state.finger.q_msr_rad = state.finger.q_cmd_rad = setup.q_rest_finger_rad;
    state.tactile.contact = true;
    state.tactile.force_N = 1.0;
    state.tactile.p_s_cop_m = plan.track_target_m;
  }
  Command run(SelfTouchController& c, int cycles) {
    Command cmd;
    for (int i = 0; i < cycles; ++i) {
      cmd = c.step(state, Duration(0.004));
      state.time_s += 0.004;
      state.palm.q_cmd_rad = state.palm.q_msr_rad = cmd.palm_q_cmd_rad;
      state.finger.q_cmd_rad = state.finger.q_msr_rad = cmd.finger_q_cmd_rad;
    }
    return cmd;
  }
};

TEST(StateMachine, ApproachMovesTowardsThePalmUntilTheForceIsReached) {
  Harness h;
  h.state.tactile.contact = false;
  h.state.tactile.force_N = 0.0;
  h.config.k_orient_per_s = h.config.k_roll_per_s = 0.0;  // isolate the force term
  SelfTouchController c(h.setup, h.config, h.plan);
  const Command cmd = h.run(c, 5);
  EXPECT_EQ(cmd.phase, Phase::kApproach);
  // The finger tip moves along −z of pc (into the palm) at the approach speed limit.
  const Twist V_tip = shiftTwist(cmd.V_g_finger, cmd.X_g_fc.translation());
  const Eigen::Vector3d v_s = cmd.X_g_s.linear().transpose() * V_tip.head<3>();
  EXPECT_NEAR(v_s.z(), -h.config.approach_speed_m_s, 1e-12);
  EXPECT_NEAR(v_s.head<2>().norm(), 0.0, 1e-12);
  EXPECT_GT(cmd.finger_qd_rad_s.norm(), 0.0);
  EXPECT_EQ(cmd.palm_qd_rad_s.norm(), 0.0);  // the palm waits
  h.state.tactile.contact = true;
  h.state.tactile.force_N = 1.0;
  EXPECT_EQ(h.run(c, 10).phase, Phase::kTrack);
}

TEST(StateMachine, TrackMovesThePalmThenReleasesAndEnds) {
  Harness h;
  SelfTouchController c(h.setup, h.config, h.plan);
  bool palm_moved = false;
  Command cmd;
  for (int i = 0; i < 2000 && cmd.phase != Phase::kDone; ++i) {
    cmd = h.run(c, 1);
    palm_moved = palm_moved || cmd.palm_qd_rad_s.norm() > 0.0;
    if (cmd.phase == Phase::kRelease) h.state.tactile.contact = false;  // the finger lifts off
  }
  EXPECT_TRUE(palm_moved);
  EXPECT_EQ(cmd.phase, Phase::kDone);
  EXPECT_EQ(cmd.stop_reason, StopReason::kNone);
}

struct Trigger {
  const char* name;
  void (*apply)(State&);
  StopReason expected;
};

class SafetyTrigger : public ::testing::TestWithParam<Trigger> {};

TEST_P(SafetyTrigger, EndsInASafeStopThatHoldsPosition) {
  Harness h;
  SelfTouchController c(h.setup, h.config, h.plan);
  Command cmd = h.run(c, 40);  // tracking
  ASSERT_EQ(cmd.phase, Phase::kTrack);
  GetParam().apply(h.state);
  cmd = h.run(c, 30);  // contact-loss timeout 0.1 s = 25 cycles
  EXPECT_EQ(cmd.phase, Phase::kSafeStop);
  EXPECT_EQ(cmd.stop_reason, GetParam().expected);
  // Holds: commands equal the last commanded positions, zero velocity, and it stays stopped even
  // when the fault clears.
  EXPECT_EQ(cmd.finger_qd_rad_s.norm(), 0.0);
  EXPECT_EQ(cmd.palm_qd_rad_s.norm(), 0.0);
  EXPECT_EQ(cmd.finger_q_cmd_rad, h.state.finger.q_cmd_rad);
  Harness fresh;
  h.state.tactile = fresh.state.tactile;
  h.state.palm.commanding = h.state.finger.commanding = true;
  h.state.palm.quality = h.state.finger.quality = FriQuality::kPerfect;
  EXPECT_EQ(h.run(c, 5).phase, Phase::kSafeStop);
  c.reset();
  EXPECT_EQ(c.phase(), Phase::kApproach);
}

INSTANTIATE_TEST_SUITE_P(
    Controller, SafetyTrigger,
    ::testing::Values(
        Trigger{"force_spike", [](State& s) { s.tactile.force_N = 6.0; }, StopReason::kForceLimit},
        Trigger{"stale_sensor", [](State& s) { s.tactile.age_s = 0.05; }, StopReason::kSensorStale},
        Trigger{"contact_lost", [](State& s) { s.tactile.contact = false; }, StopReason::kContactLost},
        Trigger{"fri_drop", [](State& s) { s.finger.commanding = false; }, StopReason::kFriNotCommanding},
        Trigger{"fri_quality", [](State& s) { s.palm.quality = FriQuality::kBad; }, StopReason::kFriQuality},
        Trigger{"nan", [](State& s) { s.tactile.force_N = std::nan(""); }, StopReason::kNumerical}),
    [](const ::testing::TestParamInfo<Trigger>& i) { return std::string(i.param.name); });

TEST(Safety, ShortContactDropoutIsTolerated) {
  Harness h;
  SelfTouchController c(h.setup, h.config, h.plan);
  ASSERT_EQ(h.run(c, 40).phase, Phase::kTrack);
  h.state.tactile.contact = false;
  h.run(c, 10);  // 40 ms < 100 ms timeout
  h.state.tactile.contact = true;
  EXPECT_EQ(h.run(c, 30).phase, Phase::kTrack);
}

TEST(Safety, ContactLossIgnoredWhenDisabled) {
  Harness h;
  h.config.stop_on_contact_loss = false;
  SelfTouchController c(h.setup, h.config, h.plan);
  ASSERT_EQ(h.run(c, 40).phase, Phase::kTrack);
  h.state.tactile.contact = false;
  EXPECT_EQ(h.run(c, 50).phase, Phase::kTrack);
}

}  // namespace
}  // namespace selftouch::control
