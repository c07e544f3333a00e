#include "selftouch/control/controller.hpp"

#include <algorithm>
#include <cmath>

namespace selftouch::control {

const char* toString(Phase p) {
  switch (p) {
    case Phase::kApproach:
      return "approach";
    case Phase::kSlide:
      return "slide";
    case Phase::kTrack:
      return "track";
    case Phase::kRelease:
      return "release";
    case Phase::kDone:
      return "done";
    case Phase::kSafeStop:
      return "safe_stop";
  }
  return "?";
}

const char* toString(StopReason r) {
  switch (r) {
    case StopReason::kNone:
      return "none";
    case StopReason::kForceLimit:
      return "force_limit";
    case StopReason::kContactLost:
      return "contact_lost";
    case StopReason::kSensorStale:
      return "sensor_stale";
    case StopReason::kFriNotCommanding:
      return "fri_not_commanding";
    case StopReason::kFriQuality:
      return "fri_quality";
    case StopReason::kNumerical:
      return "numerical";
  }
  return "?";
}

SelfTouchController::SelfTouchController(const ControlSetup& setup, const ControllerConfig& config,
                                         const Plan& plan)
    : setup_(setup),
      config_(config),
      plan_(plan),
      palm_ik_(config.palm_ik),
      finger_ik_(config.finger_ik),
      servo_(config.gains) {
  palm_ik_.q_posture_rad = setup.q_rest_palm_rad;
  finger_ik_.q_posture_rad = setup.q_rest_finger_rad;
}

void SelfTouchController::reset() {
  servo_.reset();
  phase_ = Phase::kApproach;
  stop_reason_ = StopReason::kNone;
  settled_s_ = 0.0;
  no_contact_s_ = 0.0;
  had_contact_ = false;
  slide_index_ = 0;
  started_ = false;
}

void SelfTouchController::enter(Phase p, double t) {
  phase_ = p;
  phase_start_s_ = t;
  settled_s_ = 0.0;
  if (p == Phase::kTrack) need_s0_ = true;
}

StopReason SelfTouchController::checkSafety(const State& s, double dt) {
  if (!s.palm.commanding || !s.finger.commanding) return StopReason::kFriNotCommanding;
  if (s.palm.quality < config_.min_fri_quality || s.finger.quality < config_.min_fri_quality) {
    return StopReason::kFriQuality;
  }
  if (!(s.tactile.age_s <= config_.sensor_stale_s)) return StopReason::kSensorStale;  // NaN age too
  if (s.tactile.force_N > config_.force_limit_N) return StopReason::kForceLimit;
  const bool contact_phase =
      phase_ == Phase::kSlide || phase_ == Phase::kTrack || (phase_ == Phase::kApproach && had_contact_);
  if (contact_phase && !s.tactile.contact) {
    no_contact_s_ += dt;
    if (config_.stop_on_contact_loss && no_contact_s_ > config_.contact_lost_timeout_s) {
      return StopReason::kContactLost;
    }
  } else {
    no_contact_s_ = 0.0;
  }
  return StopReason::kNone;
}

Command SelfTouchController::step(const State& s, Duration dt) {
  const double h = dt.count();
  Command cmd;
  cmd.palm_q_cmd_rad = s.palm.q_cmd_rad;
  cmd.finger_q_cmd_rad = s.finger.q_cmd_rad;
  if (!started_) {
    started_ = true;
    phase_start_s_ = s.time_s;
  }
  const bool finite = s.palm.q_msr_rad.allFinite() && s.finger.q_msr_rad.allFinite() &&
                      s.palm.q_cmd_rad.allFinite() && s.finger.q_cmd_rad.allFinite() &&
                      s.tactile.p_s_cop_m.allFinite() && std::isfinite(s.tactile.force_N) && h > 0.0 &&
                      std::isfinite(h);
  if (!finite && phase_ != Phase::kSafeStop) {
    phase_ = Phase::kSafeStop;
    stop_reason_ = StopReason::kNumerical;
  }

  // Forward kinematics of both arms (measured joint angles; the finger through the nominal base).
  robot::computeKinematics(setup_.palm_arm, palm_data_, s.palm.q_msr_rad);
  const Eigen::Isometry3d& X_pb_pe = palm_data_.X_base_flange;
  const Matrix67d& J_p = palm_data_.J_base_flange;
  const Eigen::Isometry3d X_g_s = X_pb_pe * setup_.X_pe_s;
  robot::computeKinematics(setup_.finger_arm, finger_data_, s.finger.q_msr_rad);
  const Eigen::Isometry3d& X_fb_fe = finger_data_.X_base_flange;
  const Matrix67d& J_f = finger_data_.J_base_flange;
  const Eigen::Isometry3d X_fb_fc = X_fb_fe * setup_.X_fe_fc;
  const Eigen::Isometry3d X_g_fc = setup_.X_pb_fb * X_fb_fc;
  cmd.X_g_s = X_g_s;
  cmd.X_g_fc = X_g_fc;
  cmd.contact = s.tactile.contact;
  cmd.force_error_N = config_.force_N - (s.tactile.contact ? s.tactile.force_N : 0.0);
  had_contact_ = had_contact_ || s.tactile.contact;

  if (phase_ != Phase::kSafeStop && phase_ != Phase::kDone) {
    const StopReason r = checkSafety(s, h);
    if (r != StopReason::kNone) {
      phase_ = Phase::kSafeStop;
      stop_reason_ = r;
    }
  }

  // Phase logic: targets and which terms are active.
  const double t_phase = s.time_s - phase_start_s_;
  Eigen::Vector2d target = plan_.track_target_m;
  bool cop_on = false;
  bool integrate = false;
  if (phase_ == Phase::kApproach) {
    if (plan_.slide_count > 0) target = plan_.slide_targets_m[0];
    settled_s_ = (s.tactile.contact && std::abs(cmd.force_error_N) < config_.contact_force_tol_N)
                     ? settled_s_ + h
                     : 0.0;
    if (settled_s_ >= config_.approach_settle_s) {
      if (plan_.slide_count > 0) {
        slide_index_ = 0;
        enter(Phase::kSlide, s.time_s);
      } else if (plan_.track) {
        enter(Phase::kTrack, s.time_s);
      } else {
        enter(plan_.release ? Phase::kRelease : Phase::kDone, s.time_s);
      }
    }
  } else if (phase_ == Phase::kSlide) {
    target = plan_.slide_targets_m[static_cast<std::size_t>(slide_index_)];
    cop_on = true;
    integrate = true;
    const Eigen::Vector2d e = target - s.tactile.p_s_cop_m;
    settled_s_ = (s.tactile.contact && e.norm() < config_.slide_tol_m) ? settled_s_ + h : 0.0;
    if (settled_s_ >= config_.slide_settle_s || t_phase > config_.slide_timeout_s) {
      ++slide_index_;
      phase_start_s_ = s.time_s;
      settled_s_ = 0.0;
      if (slide_index_ >= plan_.slide_count) {
        slide_index_ = plan_.slide_count - 1;
        if (plan_.track) {
          enter(Phase::kTrack, s.time_s);
        } else {
          enter(plan_.release ? Phase::kRelease : Phase::kDone, s.time_s);
        }
      }
    }
    cmd.slide_index = slide_index_;
  } else if (phase_ == Phase::kTrack) {
    cop_on = true;
    integrate = true;
  }
  if (phase_ == Phase::kTrack && need_s0_) {
    need_s0_ = false;
    // Start pose of the palm trajectory: where the palm is commanded to be now.
    X_g_s0_ = robot::flangePose(setup_.palm_arm, s.palm.q_cmd_rad) * setup_.X_pe_s;
  }
  cmd.cop_target_m = target;

  if (phase_ == Phase::kSafeStop || phase_ == Phase::kDone) {
    cmd.phase = phase_;
    cmd.stop_reason = stop_reason_;
    cmd.cop_error_m =
        s.tactile.contact ? Eigen::Vector2d(target - s.tactile.p_s_cop_m) : Eigen::Vector2d::Zero();
    return cmd;  // hold: last commanded positions, zero velocity
  }

  // Palm: open-loop Cartesian trajectory, resolved on the commanded joint angles.
  Vector7d qd_palm = Vector7d::Zero();
  if (phase_ == Phase::kTrack) {
    const double tt = (s.time_s + h) - phase_start_s_ - config_.track_settle_s;  // where to be next cycle
    const TrajectorySample ts = plan_.trajectory.sample(tt);
    cmd.palm_moving = ts.moving;
    cmd.motion_index = ts.motion_index;
    cmd.trajectory_time_s = tt;
    if (ts.finished && tt > plan_.trajectory.duration() + config_.track_settle_s) {
      enter(plan_.release ? Phase::kRelease : Phase::kDone, s.time_s);
    } else if (tt >= 0.0) {
      robot::computeKinematics(setup_.palm_arm, palm_cmd_data_, s.palm.q_cmd_rad);
      const Eigen::Isometry3d& X_pb_pe_cmd = palm_cmd_data_.X_base_flange;
      const Matrix67d& J_cmd = palm_cmd_data_.J_base_flange;
      const Eigen::Isometry3d X_g_s_cmd = X_pb_pe_cmd * setup_.X_pe_s;
      const Eigen::Isometry3d X_g_s_des = X_g_s0_ * ts.X_s0_s;
      Twist V = Twist::Zero();
      V.head<3>() = X_g_s0_.linear() * ts.V_s0.head<3>();
      V.tail<3>() = X_g_s0_.linear() * ts.V_s0.tail<3>();
      V.head<3>() += config_.palm_pose_gain_per_s * (X_g_s_des.translation() - X_g_s_cmd.translation());
      V.tail<3>() +=
          config_.palm_pose_gain_per_s * logSO3(X_g_s_des.linear() * X_g_s_cmd.linear().transpose());
      const Matrix67d J_s = robot::shiftJacobian(J_cmd, X_pb_pe_cmd.translation(), X_g_s_cmd.translation());
      qd_palm = robot::resolvedRate(setup_.palm_arm, palm_ik_, J_s, s.palm.q_cmd_rad, V, h).qd_radps;
    }
  }

  // Finger: the three twists in the palm contact frame pc.
  Eigen::Vector2d p_s_c = s.tactile.p_s_cop_m;
  if (!s.tactile.contact) {
    const Eigen::Vector3d p_s_tip = X_g_s.inverse() * X_g_fc.translation();  // tip projected on the surface
    p_s_c = p_s_tip.head<2>();
  }
  Eigen::Isometry3d X_g_pc = X_g_s;
  X_g_pc.translation() = X_g_s * Eigen::Vector3d(p_s_c.x(), p_s_c.y(), 0.0);

  FeatureError e;
  e.force_N = cmd.force_error_N;
  e.cop_valid = cop_on && s.tactile.contact;
  if (s.tactile.contact) e.cop_m = target - s.tactile.p_s_cop_m;
  cmd.cop_error_m = s.tactile.contact ? e.cop_m : Eigen::Vector2d::Zero();

  const Variant variant = phase_ == Phase::kTrack ? config_.variant : Variant::kComposite;
  Twist V_tact = Twist::Zero();
  if (phase_ == Phase::kRelease) {
    V_tact.z() = config_.release_speed_m_s;  // away from the palm
    if (t_phase * config_.release_speed_m_s >= config_.release_distance_m) enter(Phase::kDone, s.time_s);
  } else if (variant != Variant::kFeedForward) {
    V_tact = servo_.update(e, h, integrate, integrate && s.tactile.contact);
    if (phase_ == Phase::kApproach)
      V_tact.z() = std::clamp(V_tact.z(), -config_.approach_speed_m_s, config_.approach_speed_m_s);
  }
  const Twist V_pc_orient =
      orientationTwist(X_g_pc.linear(), X_g_fc.linear(), config_.k_orient_per_s, config_.k_roll_per_s);
  const Twist V_g_palm = spatialFromPointTwist(J_p * qd_palm, X_pb_pe.translation());  // Eq. 4
  const Twist V_pc_ff = feedForwardTwist(V_g_palm, X_g_pc);
  const Twist V_g = compositeTwist(variant, V_tact, V_pc_ff, V_pc_orient, X_g_pc);
  cmd.V_g_finger = V_g;

  // To the finger base (nominal model), as the twist of the tip point, and DLS.
  const Eigen::Matrix3d R_fb_g = setup_.X_pb_fb.linear().transpose();
  const Twist V_g_tip = shiftTwist(V_g, X_g_fc.translation());
  Twist V_fb_tip;
  V_fb_tip.head<3>() = R_fb_g * V_g_tip.head<3>();
  V_fb_tip.tail<3>() = R_fb_g * V_g_tip.tail<3>();
  const Matrix67d J_tip = robot::shiftJacobian(J_f, X_fb_fe.translation(), X_fb_fc.translation());
  const Vector7d qd_finger =
      robot::resolvedRate(setup_.finger_arm, finger_ik_, J_tip, s.finger.q_cmd_rad, V_fb_tip, h).qd_radps;

  cmd.palm_qd_rad_s = qd_palm;
  cmd.finger_qd_rad_s = qd_finger;
  cmd.palm_q_cmd_rad = s.palm.q_cmd_rad + qd_palm * h;
  cmd.finger_q_cmd_rad = s.finger.q_cmd_rad + qd_finger * h;
  if (!cmd.palm_q_cmd_rad.allFinite() || !cmd.finger_q_cmd_rad.allFinite()) {
    phase_ = Phase::kSafeStop;
    stop_reason_ = StopReason::kNumerical;
    cmd.palm_q_cmd_rad = s.palm.q_cmd_rad;
    cmd.finger_q_cmd_rad = s.finger.q_cmd_rad;
    cmd.palm_qd_rad_s.setZero();
    cmd.finger_qd_rad_s.setZero();
  }
  cmd.phase = phase_;
  cmd.stop_reason = stop_reason_;
  return cmd;
}

}  // namespace selftouch::control
