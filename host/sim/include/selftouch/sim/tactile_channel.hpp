// The sensing path of the simulated world: what happens between the true contact (ContactTruth)
// and the TactileSample the controller reads. The runner calls frame() at the scan rate (1.9 kHz)
// and read() at the control rate; read() returns the mean of the frames received since the
// previous read (the paper's "appropriately reduced tactile feedback rate", §IV).
//
// Implementations: IdealTactileChannel (an analytic sensor: the true contact point plus Gaussian
// noise; isolates control from sensing in tests) and FirmwareTactileChannel (firmware_channel.hpp:
// taxel frame simulator → the real firmware core → USB stream encoding → host decoder).
#pragma once

#include <cstdint>
#include <random>

#include "selftouch/control/controller.hpp"
#include "selftouch/sim/world.hpp"

namespace selftouch::sim {

/// What reached the host over the sensing path during a run.
struct ChannelStats {
  std::uint64_t frames = 0;         // scan frames simulated (excluding stalls)
  std::uint64_t samples = 0;        // feature samples the host received
  std::uint64_t lost = 0;           // feature messages missing by sequence number
  std::uint64_t stream_errors = 0;  // CRC errors + bad messages + resyncs on the host side
};

class TactileChannel {
 public:
  virtual ~TactileChannel() = default;
  [[nodiscard]] virtual ChannelStats stats() const = 0;
  /// One scan frame at time t_s with the contact as it is now.
  virtual void frame(double t_s, const ContactTruth& truth) = 0;
  /// The controller's sample at t_s.
  virtual control::TactileSample read(double t_s) = 0;
  /// Fault injection: a stalled stream delivers no frames (the sample goes stale).
  void setStalled(bool stalled) { stalled_ = stalled; }
  [[nodiscard]] bool stalled() const { return stalled_; }

 protected:
  bool stalled_ = false;
};

/// Accumulates per-frame measurements and averages them at read().
class FrameAverager {
 public:
  void add(double t_s, bool contact, const Eigen::Vector2d& p_s_cop_m, double force_N);
  control::TactileSample read(double t_s);

 private:
  control::TactileSample last_{};
  double last_frame_t_s_ = -1e9;
  int n_ = 0;
  int n_contact_ = 0;
  Eigen::Vector2d sum_cop_ = Eigen::Vector2d::Zero();
  double sum_force_ = 0.0;
};

struct IdealSensorParams {
  double cop_noise_m = 0.05e-3;  // per frame, σ
  double force_noise_N = 0.005;  // per frame, σ
  double contact_threshold_N = 0.03;
  std::uint64_t seed = 1;
};

class IdealTactileChannel final : public TactileChannel {
 public:
  explicit IdealTactileChannel(const IdealSensorParams& params = {});
  void frame(double t_s, const ContactTruth& truth) override;
  [[nodiscard]] ChannelStats stats() const override { return {frames_, frames_, 0, 0}; }
  control::TactileSample read(double t_s) override { return averager_.read(t_s); }

 private:
  IdealSensorParams params_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  FrameAverager averager_;
  std::uint64_t frames_ = 0;
};

}  // namespace selftouch::sim
