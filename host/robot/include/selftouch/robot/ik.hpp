// Damped-least-squares resolved-rate inverse kinematics with joint-limit avoidance, velocity
// clamping and an optional null-space posture term. Pure, allocation-free, exception-free,
// real-time safe.
//
// One call maps a desired twist V (same frame and reference point as the Jacobian J you pass,
// normally J_base_tool) to joint velocities q̇ for the next period dt:
//
//   1. Per-joint velocity bounds for this step: |q̇| ≤ velocity_scale·qd_max, and a velocity damper
//      near the position limits: inside `limit_margin_rad` of a limit the speed towards it shrinks
//      linearly to zero at the limit; q + q̇·dt never crosses a limit. With `limit_keepout_rad` > 0
//      "the limit" is q_max − keepout (q_min + keepout): the joints stay that far inside the model's
//      limits (e.g. outside the FRI command guard's margin); a joint already inside the keep-out
//      band may move away from the limit but not towards it.
//   2. Damped pseudo-inverse q̇ = q̇₀ + Jᵀ(JJᵀ + λ²I)⁻¹(V − J·q̇₀), where q̇₀ is the secondary
//      (null-space) task: posture_gain·(q_posture − q). λ grows as the manipulability
//      w = √det(JJᵀ) drops below `manipulability_threshold` (Nakamura):
//      λ² = λ_min² + (λ_max² − λ_min²)·(1 − w/w₀)² for w < w₀, λ_min² otherwise.
//   3. Saturation in the null space (Flacco et al. 2012, simplified): a joint that violates its
//      bounds is frozen at the bound and the task is re-solved with the remaining joints; repeat
//      (at most 7 times). If every joint is frozen, or bounds remain violated, the result is clipped
//      joint-wise (`clipped` = true) so that the bounds always hold.
#pragma once

#include <cstdint>

#include "selftouch/host/config.hpp"
#include "selftouch/robot/arm_model.hpp"
#include "selftouch/robot/kinematics.hpp"

namespace selftouch::robot {

struct IkParams {
  double damping_max = 0.05;               // λ_max, used at w = 0 (units of the task: m/s, rad/s)
  double damping_min = 1e-4;               // λ_min, always present (keeps JJᵀ + λ²I invertible)
  double manipulability_threshold = 0.01;  // w₀ (LWR 4+: w ≈ 0.02–0.1 in typical poses)
  double velocity_scale = 1.0;             // fraction of the model's qd_max that IK may use, (0, 1]
  double limit_margin_rad = 0.1;           // width of the velocity damper zone at each limit
  double limit_keepout_rad = 0.0;          // the joints stay this far inside the model's limits
  double posture_gain_1ps = 0.0;           // null-space pull towards q_posture (1/s); 0 = off
  JointVector q_posture_rad = JointVector::Zero();
};

/// Reads IkParams from `section` (all keys optional): damping_max, damping_min,
/// manipulability_threshold, velocity_scale, limit_margin_deg, limit_keepout_deg, posture_gain_1ps,
/// q_posture_deg.
IkParams loadIkParams(const host::Config& cfg, const std::string& section);
std::set<std::string> ikParamKeys(const std::string& section);

struct IkResult {
  JointVector qd_radps = JointVector::Zero();
  JointVector qd_lower_radps = JointVector::Zero();  // the bounds that applied in this step
  JointVector qd_upper_radps = JointVector::Zero();
  std::uint8_t saturated_mask = 0;  // bit i: joint i was frozen at a bound
  bool clipped = false;             // the final joint-wise clip was needed (task direction lost)
  double manipulability = 0.0;      // w = √det(JJᵀ) of the full Jacobian
  double damping = 0.0;             // λ used
  double task_residual = 0.0;       // ‖J·q̇ − V‖ (0 when the task is met exactly)
};

/// One resolved-rate step (see the header comment). `V` is in the frame and at the reference point
/// of `J`; dt_s > 0 is the period the velocity will be applied for.
IkResult resolvedRate(const ArmModel& model, const IkParams& params, const Jacobian& J,
                      const JointVector& q_rad, const Twist& V, double dt_s);

struct PoseIkOptions {
  double gain_1ps = 20.0;  // V = gain·poseError (1/s)
  double dt_s = 0.01;      // virtual period of each iteration
  int max_iterations = 2000;
  double tolerance_m = 1e-6;
  double tolerance_rad = 1e-6;
};

struct PoseIkResult {
  JointVector q_rad = JointVector::Zero();
  int iterations = 0;
  bool converged = false;
  double position_error_m = 0.0;
  double orientation_error_rad = 0.0;
};

/// Iterates resolvedRate from q_seed until the tool reaches X_base_tool_target (within tolerance)
/// or max_iterations; joint limits hold at every iterate. Uses `data` as scratch (on return it holds
/// the kinematics of the result). Allocation-free.
PoseIkResult solvePoseIk(const ArmModel& model, const IkParams& params, ArmData& data,
                         const Eigen::Isometry3d& X_base_tool_target, const JointVector& q_seed_rad,
                         const PoseIkOptions& options = {});

}  // namespace selftouch::robot
