#include "selftouch/robot/spatial.hpp"

#include <algorithm>
#include <cmath>

namespace selftouch::robot {

Eigen::Matrix3d expSO3(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const double theta = std::sqrt(theta2);
  double a = 0.0;  // sin θ / θ
  double b = 0.0;  // (1 − cos θ) / θ²
  if (theta < 1e-4) {
    // Taylor series: the closed forms lose all digits to cancellation here.
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  const Eigen::Matrix3d W = skew(w);
  return Eigen::Matrix3d::Identity() + a * W + b * W * W;
}

Eigen::Vector3d logSO3(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d s = unskew(R);  // = sin θ · axis
  const double sin_theta = s.norm();
  const double cos_theta = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  const double theta = std::atan2(sin_theta, cos_theta);
  if (cos_theta > -0.9) {
    // θ/sinθ is well conditioned away from π; series near 0.
    const double k = (theta < 1e-4) ? 1.0 + theta * theta / 6.0 : theta / sin_theta;
    return k * s;
  }
  // Near π the antisymmetric part vanishes; recover the axis from the symmetric part
  // R + Rᵀ = 2 cosθ I + 2 (1 − cosθ) a aᵀ, using its largest diagonal entry.
  const double one_minus_cos = 1.0 - cos_theta;
  Eigen::Index i = 0;
  R.diagonal().maxCoeff(&i);
  Eigen::Vector3d axis;
  const double ai = std::sqrt(std::max(0.0, (R(i, i) - cos_theta) / one_minus_cos));
  for (Eigen::Index j = 0; j < 3; ++j) {
    axis(j) = (j == i) ? ai : (R(i, j) + R(j, i)) / (2.0 * one_minus_cos * ai);
  }
  axis.normalize();
  if (axis.dot(s) < 0.0) axis = -axis;
  return theta * axis;
}

namespace {

// Coefficients of V(w) = I + b ŵ + c ŵ² with b = (1 − cos θ)/θ², c = (θ − sin θ)/θ³.
void seCoefficients(double theta, double& b, double& c) {
  const double t2 = theta * theta;
  if (theta < 1e-4) {
    b = 0.5 - t2 / 24.0;
    c = 1.0 / 6.0 - t2 / 120.0;
  } else {
    b = (1.0 - std::cos(theta)) / t2;
    c = (theta - std::sin(theta)) / (t2 * theta);
  }
}

}  // namespace

Eigen::Isometry3d expSE3(const Twist& xi) {
  const Eigen::Vector3d rho = xi.head<3>();
  const Eigen::Vector3d w = xi.tail<3>();
  double b = 0.0;
  double c = 0.0;
  seCoefficients(w.norm(), b, c);
  const Eigen::Matrix3d W = skew(w);
  const Eigen::Matrix3d V = Eigen::Matrix3d::Identity() + b * W + c * W * W;
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = expSO3(w);
  X.translation() = V * rho;
  return X;
}

Twist logSE3(const Eigen::Isometry3d& X) {
  const Eigen::Vector3d w = logSO3(X.linear());
  const double theta = w.norm();
  const Eigen::Matrix3d W = skew(w);
  // V⁻¹ = I − ½ŵ + d ŵ², d = (1 − θ sinθ / (2(1 − cosθ))) / θ²  (series: 1/12 + θ²/720).
  double d = 0.0;
  if (theta < 1e-3) {
    d = 1.0 / 12.0 + theta * theta / 720.0;
  } else {
    d = (1.0 - theta * std::sin(theta) / (2.0 * (1.0 - std::cos(theta)))) / (theta * theta);
  }
  const Eigen::Matrix3d V_inv = Eigen::Matrix3d::Identity() - 0.5 * W + d * W * W;
  Twist xi;
  xi.head<3>() = V_inv * X.translation();
  xi.tail<3>() = w;
  return xi;
}

Matrix6 adjoint(const Eigen::Isometry3d& X_AB) {
  const Eigen::Matrix3d& R = X_AB.linear();
  Matrix6 ad;
  ad.topLeftCorner<3, 3>() = R;
  ad.topRightCorner<3, 3>() = skew(X_AB.translation()) * R;
  ad.bottomLeftCorner<3, 3>().setZero();
  ad.bottomRightCorner<3, 3>() = R;
  return ad;
}

Matrix6 adjointInverse(const Eigen::Isometry3d& X_AB) {
  // Ad(X_BA) with R_BA = Rᵀ, p_BA = −Rᵀ p  →  top-right = skew(−Rᵀp)·Rᵀ = −Rᵀ·skew(p).
  const Eigen::Matrix3d Rt = X_AB.linear().transpose();
  Matrix6 ad;
  ad.topLeftCorner<3, 3>() = Rt;
  ad.topRightCorner<3, 3>() = -Rt * skew(X_AB.translation());
  ad.bottomLeftCorner<3, 3>().setZero();
  ad.bottomRightCorner<3, 3>() = Rt;
  return ad;
}

Eigen::Matrix3d rotationFromRpy(double roll_rad, double pitch_rad, double yaw_rad) {
  return (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch_rad, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll_rad, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Isometry3d poseFromXyzRpy(const Eigen::Vector3d& p_m, const Eigen::Vector3d& rpy_rad) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = rotationFromRpy(rpy_rad.x(), rpy_rad.y(), rpy_rad.z());
  X.translation() = p_m;
  return X;
}

}  // namespace selftouch::robot
