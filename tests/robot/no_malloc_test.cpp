// Proves the real-time path of the robot layer allocates nothing: FK + Jacobians + DLS IK +
// pose IK + ImpedanceArm::step run with Eigen's malloc check armed (EIGEN_RUNTIME_NO_MALLOC is a
// public definition of selftouch::host_robot, so the library's Eigen code is compiled with the check)
// AND with the global operator new replaced by a counting one (catches non-Eigen allocations too).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "selftouch/robot/ik.hpp"
#include "selftouch/robot/impedance_arm.hpp"
#include "selftouch/robot/kinematics.hpp"
#include "selftouch/robot/spatial.hpp"

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "EIGEN_RUNTIME_NO_MALLOC must be defined by selftouch::host_robot"
#endif

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace selftouch::robot {
namespace {

class NoMallocScope {
 public:
  NoMallocScope() : start_(g_allocations.load()) { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMallocScope() { Eigen::internal::set_is_malloc_allowed(true); }
  [[nodiscard]] long allocations() const { return g_allocations.load() - start_; }

 private:
  long start_;
};

TEST(NoMalloc, CountingNewSeesAllocations) {
  // Positive control: the counter works, so a zero below means something.
  const long before = g_allocations.load();
  auto* p = new int(3);
  EXPECT_EQ(g_allocations.load() - before, 1);
  delete p;
}

TEST(NoMallocDeathTest, EigenCheckIsArmed) {
  // Positive control for Eigen's check: a dynamic-size matrix must trip it.
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::MatrixXd m(20, 20);
        m.setZero();
      },
      "");
}

TEST(NoMalloc, KinematicsIkAndImpedanceStepAllocateNothing) {
  const ArmModel model = ArmModel::lwr4();
  ArmData data;
  ImpedanceArm arm(model, {}, (JointVector() << 0.1, 0.5, -0.2, -1.0, 0.3, 0.7, 0.0).finished());
  IkParams params;
  params.posture_gain_1ps = 0.5;
  JointVector q = arm.q();
  const Twist V = (Twist() << 0.01, 0.02, -0.01, 0.0, 0.05, 0.0).finished();
  const Eigen::Isometry3d target = toolPose(model, q + JointVector::Constant(0.05));
  double sink = 0.0;
  {
    NoMallocScope scope;
    for (int k = 0; k < 200; ++k) {
      computeKinematics(model, data, q);
      const IkResult r = resolvedRate(model, params, data.J_base_tool, q, V, 0.001);
      q += r.qd_radps * 0.001;
      ASSERT_TRUE(arm.step(0.001, q, JointVector::Constant(0.1)));
      ASSERT_TRUE(arm.stepWithToolWrench(0.001, q, (Wrench() << 0, 0, -5, 0, 0, 0).finished()));
      const Matrix6 ad = adjoint(data.X_base_tool);
      const Twist e = poseError(data.X_base_tool, target);
      sink += ad(0, 0) + e(0) + logSE3(expSE3(V)).norm() + transformWrench(data.X_base_tool, V)(0);
    }
    // A saturating, clipped and singular case too.
    computeKinematics(model, data, JointVector::Zero());
    sink += resolvedRate(model, params, data.J_base_tool, JointVector::Zero(), V * 1000.0, 0.001).qd_radps(0);
    const PoseIkResult pr = solvePoseIk(model, params, data, target, arm.q());
    sink += pr.q_rad(0);
    EXPECT_EQ(scope.allocations(), 0);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace selftouch::robot
