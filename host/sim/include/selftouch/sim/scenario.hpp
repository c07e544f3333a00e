// Scenario files (scenarios/*.ini, read with selftouch::host::Config; docs/experiments.md) and the
// lockstep runner of the closed loop:
//
//   world physics (sub-stepped) ─► tactile channel frame() at frame_hz ─► read() at control_hz
//     ─► SelfTouchController::step() ─► joint position commands (interpolated per frame) ─► world
//
// A scenario holds the world, sensor, rates, controller and motion settings shared by its runs,
// and a list of runs ([run.NAME] sections): each run starts from the same initial pose (finger held
// just off the palm, not touching), approaches, optionally slides to targets, optionally tracks
// the moving palm with one controller variant, and releases.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "selftouch/calib/contact_pairs.hpp"
#include "selftouch/control/controller.hpp"
#include "selftouch/host/config.hpp"
#include "selftouch/sim/tactile_channel.hpp"
#include "selftouch/sim/world.hpp"

namespace selftouch::sim {

enum class SensorModel { kIdeal, kFirmware };

struct MotionSpec {
  control::MotionAxis axis = control::MotionAxis::kTx;
  double amount = 0.0;      // m or rad (the outbound leg of a round trip)
  double peak_speed = 0.0;  // m/s or rad/s
};

struct RunSpec {
  std::string name;
  control::Variant variant = control::Variant::kComposite;
  std::vector<Eigen::Vector2d> slide_targets_m;  // frame s
  Eigen::Vector2d track_target_m = Eigen::Vector2d::Zero();
  std::vector<MotionSpec> motions;  // round trips; empty + track = hold still
  bool track = false;
  bool release = true;
  bool stop_on_contact_loss = true;
  bool collect_pairs = false;  // sample calibration contact pairs while tracking
  double max_time_s = 120.0;
  // Fault injection (safety tests): at fault_time_s (simulated, from the run start) …
  std::string fault;  // "", "stall_sensor", "force_spike", "fri_drop", "fri_quality"
  double fault_time_s = -1.0;
};

struct Scenario {
  std::string name;
  std::string origin;  // file the scenario was read from
  WorldConfig world;
  Eigen::Isometry3d X_pb_fb_nominal = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_g_s_start = Eigen::Isometry3d::Identity();  // palm sensor pose at the start (truth)
  Eigen::Vector2d finger_offset_m = Eigen::Vector2d::Zero();      // initial tip vs first target
  double finger_gap_m = 4e-3;
  SensorModel sensor = SensorModel::kIdeal;
  IdealSensorParams ideal_sensor{};
  std::uint64_t seed = 1;
  double control_hz = 250.0;
  double frame_hz = 1900.0;
  control::ControllerConfig controller{};
  double motion_pause_s = 0.5;
  std::vector<RunSpec> runs;
  // Calibration in the loop (issue 6).
  bool calibrate = false;
  int samples_per_direction = 10;
  double heldout_period_s = 0.25;
  std::vector<std::string> calibration_sources;  // runs whose sampled pairs are fitted (pooled)
  std::string continuous_source;  // optional: a long run fitted on its own for comparison (drift)
  std::vector<std::string> recalibrated_runs;  // re-run with the calibrated model
};

/// Reads a scenario; every unknown key is an error naming the file and the key.
Scenario loadScenario(const host::Config& config);
/// The built-in scenarios/ directory (compile-time) + "/<name>.ini", or `name` if it is a path.
std::string scenarioPath(const std::string& name_or_path);

/// One row of the run's time series (one control cycle).
struct LogRow {
  double t_s = 0.0;
  control::Phase phase = control::Phase::kApproach;
  bool contact = false;
  double force_N = 0.0;                                        // measured
  double force_error_N = 0.0;                                  // desired − measured
  Eigen::Vector2d cop_error_m = Eigen::Vector2d::Zero();       // target − measured
  Eigen::Vector2d cop_true_error_m = Eigen::Vector2d::Zero();  // target − true contact point
  double true_force_N = 0.0;
  int motion_index = -1;
  bool palm_moving = false;
  Eigen::Vector3d p_g_palm_m = Eigen::Vector3d::Zero();       // sensor origin (truth)
  Eigen::Vector3d r_g_palm_rad = Eigen::Vector3d::Zero();     // sensor orientation, rotation vector
  Eigen::Vector3d p_g_tip_m = Eigen::Vector3d::Zero();        // finger tip end (truth)
  Eigen::Vector3d p_g_tip_model_m = Eigen::Vector3d::Zero();  // finger tip end (nominal model)
};

struct RunMetrics {
  int track_samples = 0;
  double cop_rms_mm = 0.0;  // |target − measured COP| over tracking samples with contact
  double cop_max_mm = 0.0;
  double cop_true_rms_mm = 0.0;  // |target − true tip position| over all tracking samples (truth)
  double cop_true_max_mm = 0.0;
  double force_rms_N = 0.0;
  double force_max_N = 0.0;
  double contact_lost_s = 0.0;  // time without contact during the tracking phase
  double sim_time_s = 0.0;
  double wall_time_s = 0.0;
  double cpu_time_s = 0.0;  // CPU time of the simulating thread
  ChannelStats sensor{};    // the sensing path over the whole run
  bool completed = false;  // reached kDone without a safe stop
  control::StopReason stop_reason = control::StopReason::kNone;
  control::Phase final_phase = control::Phase::kApproach;
  double approach_time_s = -1.0;  // time to reach the settled desired force
};

struct RunResult {
  std::string name;
  control::Variant variant = control::Variant::kComposite;
  bool calibrated_model = false;
  RunMetrics metrics;
  std::vector<LogRow> rows;
  // Contact pairs (issue 6 item 1; docs/calibration.md), phase "RUN:AXIS": the contact as each arm's
  // nominal kinematics sees it (palm: COP on the surface; finger: tip end raised by the foam
  // penetration at the measured force, along the stick).
  std::vector<calib::ContactPair> pairs;    // sampled per motion direction (samples_per_direction)
  std::vector<calib::ContactPair> heldout;  // continuous samples (heldout_period_s), never fitted
};

/// Runs one run of the scenario with the given model of the base transform.
RunResult runScenario(const Scenario& scenario, const RunSpec& run, const Eigen::Isometry3d& X_pb_fb_model);

/// The contact pair as seen by the nominal kinematics (set-up independent helper).
calib::ContactPair makePair(const Scenario& scenario, double t_s, const control::Vector7d& q_palm,
                            const control::Vector7d& q_finger, const control::TactileSample& tactile,
                            std::string phase);

/// Writes a run's time series as CSV (atomically; docs/experiments.md lists the columns).
void writeRunCsv(const std::string& path, const RunResult& run);

/// Factory for the scenario's sensing path.
std::unique_ptr<TactileChannel> makeChannel(const Scenario& scenario);

}  // namespace selftouch::sim
