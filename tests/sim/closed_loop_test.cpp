// The closed loop on a short version of the paper's comparison (same scenario for every variant):
// composite beats feedback and feed-forward, meets the bars, never loses contact; feed-forward
// drifts by millimetres because of the base error; every safety trigger ends in a safe stop.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "selftouch/host/config.hpp"
#include "selftouch/host/error.hpp"
#include "selftouch/sim/scenario.hpp"

namespace selftouch::sim {
namespace {

const char* kShortScenario = R"ini(
[scenario]
name = short
runs = composite, feedback, feedforward, stall, spike, fri_drop, fri_quality
[world]
base_error_mm = 6, -5, 4
base_error_deg = 0.5, -0.6, 0.6
[sensor]
model = ideal
[controller]
kp_cop_per_s = 6
ki_cop_per_s2 = 6
kp_force_mm_per_Ns = 10
ki_force_mm_per_Ns2 = 20
track_settle_s = 0.5
[motion]
translation_mm = 20
rotation_deg = 5
pause_s = 0.2
[run.composite]
variant = composite
slide = 8,8
track = x, ry
[run.feedback]
variant = feedback
slide = 8,8
track = x, ry
stop_on_contact_loss = false
[run.feedforward]
variant = feedforward
slide = 8,8
track = x, ry
stop_on_contact_loss = false
[run.stall]
track = x
fault = stall_sensor
fault_time_s = 4
[run.spike]
track = x
fault = force_spike
fault_time_s = 4
[run.fri_drop]
track = x
fault = fri_drop
fault_time_s = 4
[run.fri_quality]
track = x
fault = fri_quality
fault_time_s = 4
)ini";

// Each test runs only the runs it needs (CTest runs every test in its own process).
std::map<std::string, RunResult> runAll(std::initializer_list<const char*> names) {
  const Scenario sc = loadScenario(host::Config::parse(kShortScenario, "<short>"));
  std::map<std::string, RunResult> out;
  for (const char* name : names) {
    for (const auto& run : sc.runs) {
      if (run.name == name) out[name] = runScenario(sc, run, sc.X_pb_fb_nominal);
    }
  }
  return out;
}

TEST(ClosedLoop, CompositeMeetsTheBarsAndNeverLosesContact) {
  const auto results = runAll({"composite"});
  const RunResult& r = results.at("composite");
  const RunMetrics& c = r.metrics;
  EXPECT_TRUE(c.completed) << control::toString(c.stop_reason);
  EXPECT_GT(c.track_samples, 1000);
  EXPECT_LE(c.cop_rms_mm, 1.0);
  EXPECT_LE(c.force_rms_N, 0.1);
  bool touched = false;
  for (const auto& row : r.rows) {
    if (row.phase == control::Phase::kSlide || row.phase == control::Phase::kTrack) {
      touched = true;
      ASSERT_TRUE(row.contact) << "contact lost at t = " << row.t_s;
    }
  }
  EXPECT_TRUE(touched);
  EXPECT_EQ(c.contact_lost_s, 0.0);

  // The CSV time series: a comment line, the header, one row per control cycle.
  const std::string path = ::testing::TempDir() + "/selftouch_closed_loop.csv";
  writeRunCsv(path, r);
  std::ifstream in(path);
  std::string line;
  int lines = 0;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("# selftouch sim run 'composite'", 0), 0u);
  std::getline(in, line);
  EXPECT_EQ(line.rfind("t_s,phase,phase_id,contact,force_N,force_error_N,cop_error_x_mm", 0), 0u);
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, static_cast<int>(r.rows.size()));
  std::filesystem::remove(path);
}

TEST(ClosedLoop, CompositeBeatsFeedbackAndFeedForwardWhichDriftsByMillimetres) {
  const auto results = runAll({"composite", "feedback", "feedforward"});
  auto m = [&](const char* n) -> const RunMetrics& { return results.at(n).metrics; };
  EXPECT_LT(m("composite").cop_rms_mm, m("feedback").cop_rms_mm);
  EXPECT_LT(m("composite").cop_true_rms_mm, m("feedback").cop_true_rms_mm);
  EXPECT_LT(m("composite").cop_true_rms_mm, m("feedforward").cop_true_rms_mm);
  EXPECT_LT(m("composite").force_rms_N, m("feedforward").force_rms_N);
  // Feed-forward alone follows the palm through the wrong base transform: millimetres.
  EXPECT_GE(m("feedforward").cop_true_max_mm, 1.0);
  EXPECT_GE(m("feedforward").cop_true_rms_mm, 4.0 * m("composite").cop_true_rms_mm);
}

struct FaultCase {
  const char* run;
  control::StopReason expected;
  double settle_m = 2e-3;  // how far the tip may still move after the stop (compliance settling)
};
class SafetyInTheLoop : public ::testing::TestWithParam<FaultCase> {};

TEST_P(SafetyInTheLoop, EndsInASafeStop) {
  const Scenario sc = loadScenario(host::Config::parse(kShortScenario, "<short>"));
  for (const auto& run : sc.runs) {
    if (run.name != GetParam().run) continue;
    const RunResult r = runScenario(sc, run, sc.X_pb_fb_nominal);
    EXPECT_EQ(r.metrics.final_phase, control::Phase::kSafeStop);
    EXPECT_EQ(r.metrics.stop_reason, GetParam().expected) << control::toString(r.metrics.stop_reason);
    // The stop happens promptly after the fault (4 s) and the finger holds still afterwards.
    double t_stop = -1.0;
    Eigen::Vector3d tip_at_stop = Eigen::Vector3d::Zero();
    for (const auto& row : r.rows) {
      if (row.phase == control::Phase::kSafeStop && t_stop < 0.0) {
        t_stop = row.t_s;
        tip_at_stop = row.p_g_tip_model_m;
      }
    }
    ASSERT_GE(t_stop, 4.0);
    EXPECT_LT(t_stop, 4.3);
    const Eigen::Vector3d tip_end = r.rows.back().p_g_tip_model_m;
    EXPECT_LT((tip_end - tip_at_stop).norm(), GetParam().settle_m);  // holds (compliance settling)
    return;
  }
  FAIL() << "no run " << GetParam().run;
}

INSTANTIATE_TEST_SUITE_P(Sim, SafetyInTheLoop,
                         ::testing::Values(FaultCase{"stall", control::StopReason::kSensorStale},
                                           FaultCase{"spike", control::StopReason::kForceLimit, 3e-3},  // 5 mm jolt
                                           FaultCase{"fri_drop", control::StopReason::kFriNotCommanding},
                                           FaultCase{"fri_quality", control::StopReason::kFriQuality}),
                         [](const ::testing::TestParamInfo<FaultCase>& i) {
                           return std::string(i.param.run);
                         });

TEST(ScenarioFile, UnknownKeyNamesFileAndKey) {
  try {
    (void)loadScenario(host::Config::parse("[scenario]\nruns = a\n[controller]\nkp_cop = 3\n", "bad.ini"));
    FAIL() << "no error";
  } catch (const host::ConfigError& e) {
    EXPECT_EQ(e.file(), "bad.ini");
    EXPECT_EQ(e.key(), "controller.kp_cop");
  }
  try {
    (void)loadScenario(host::Config::parse("[scenario]\nruns = a\n[run.a]\nslide = 8,17\n", "bad.ini"));
    FAIL() << "no error";
  } catch (const host::ConfigError& e) {
    EXPECT_EQ(e.key(), "run.a.slide");
  }
}

TEST(ScenarioFile, ShippedScenariosLoad) {
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(SELFTOUCH_SCENARIO_DIR)) {
    if (entry.path().extension() != ".ini") continue;
    SCOPED_TRACE(entry.path().string());
    const Scenario sc = loadScenario(host::Config::load(entry.path().string()));
    EXPECT_FALSE(sc.runs.empty());
    ++n;
  }
  EXPECT_GE(n, 1);
}

}  // namespace
}  // namespace selftouch::sim
