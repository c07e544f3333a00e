// FRI simulator: a simulated KRC (KUKA robot controller) for one LWR 4+ arm that speaks the FRI 1.x
// wire protocol over UDP, so the real FriClient code runs unchanged against it. Used by the
// `selftouch fri-sim` command, by the FRI tests, and by the closed-loop simulation's real-time mode.
//
// Each cycle (period 1–10 ms, absolute-deadline timing on CLOCK_MONOTONIC) the simulated KRC:
//   1. closes the previous cycle's bookkeeping: was the MSR answered within the cycle (a CMD whose
//      reflSeqCount matches arrived before this deadline)? → the 100-packet statistics window;
//   2. derives the quality from the window (thresholds below) and runs the KRL program of the
//      configured handshake (handshake.hpp): friStart when asked and quality ≥ start_quality,
//      friStop when asked; the KRC itself falls back to monitor when quality becomes UNACCEPTABLE,
//      drives lose power, cmdFlags change in command mode, or a command is not finite;
//   3. applies the latest command (command mode: jntPos, and with the joint-impedance flags
//      jntStiffness, jntDamping, addJntTrq; monitor mode: holds the KRL position cmdJntPos; a
//      missing answer holds the previous command) and advances the robot::ImpedanceArm by one
//      period with the injected external wrench;
//   4. sends the MSR (unless a fault drops it) and collects CMDs until the next deadline.
//
// Quality from the last 100 MSRs (answer = CMD with matching reflSeqCount inside the cycle; the
// window starts full of misses, so quality rises only after ~100 good cycles, like the KRC that
// allows command mode only after the timing has been good "for some time"):
//   PERFECT      miss rate ≤ 2 % and mean answer latency ≤ 0.5·period
//   OK           miss rate ≤ 10 %
//   BAD          miss rate ≤ 30 %
//   UNACCEPTABLE otherwise
// Reported statistics: answerRate = answered/100, missRate = 1 − answerRate, latency = mean latency
// of the answered packets, jitter = max − min of those latencies, missCounter = misses since start.
//
// MSR content: msrJntPos = q; msrCartPos = X_base_tool(q); cmdJntPos = the KRL position (held in
// monitor mode, frozen at friStart); cmdJntPosFriOffset = applied command − cmdJntPos in command
// mode, 0 otherwise; cmdCartPos = X_base_tool(cmdJntPos), cmdCartPosFriOffset = identity;
// msrJntTrq = impedance-controller torque (gravity-free); estExtJntTrq = the true external torque
// Jᵀ·F; estExtTcpFT and jacobian in the task frame = tool frame, KRC row order; massMatrix =
// diag(inertia); gravity = 0; power = 0x7F with drives on; temperatures 35 °C.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "selftouch/fri/handshake.hpp"
#include "selftouch/fri/protocol.hpp"
#include "selftouch/fri/udp.hpp"
#include "selftouch/host/config.hpp"
#include "selftouch/host/seqlock.hpp"
#include "selftouch/robot/impedance_arm.hpp"

namespace selftouch::fri {

struct SimulatedKrcConfig {
  std::string name = "arm";
  std::string local_address = "0.0.0.0";
  std::uint16_t local_port = 0;  // the KRC's own UDP port (0 = ephemeral)
  std::string remote_address = "127.0.0.1";
  std::uint16_t remote_port = kDefaultPort;
  double period_s = 0.001;  // friOpen(ms), 1–10 ms
  Handshake handshake = Handshake::kStanford;
  FriQuality start_quality = FriQuality::kOk;  // friStart only at or above this quality
  robot::JointVector q0_rad = (robot::JointVector() << 0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0).finished();
  robot::ImpedanceParams impedance;
  // Fault injection (also settable at run time).
  double msr_loss = 0.0;     // probability an MSR is dropped on the way to the remote
  double cmd_loss = 0.0;     // probability a CMD is dropped on the way to the KRC
  double msr_delay_s = 0.0;  // extra delay before each MSR leaves (< period)
  std::uint32_t seed = 1;    // fault RNG seed (deterministic loss patterns)
  std::uint16_t initial_sequence = 0;
  int rt_priority = 0;  // SCHED_FIFO priority of the KRC thread (0 = leave as is)
};

/// Keys under `section`: name, local_address, local_port, remote_address, remote_port, period_ms,
/// handshake, start_quality (bad|ok|perfect), q0_deg, msr_loss, cmd_loss, msr_delay_ms, seed,
/// initial_sequence, rt_priority, the arm-model keys (robot/arm_model.hpp) and the impedance keys
/// (robot/impedance_arm.hpp).
SimulatedKrcConfig loadSimulatedKrcConfig(const host::Config& cfg, const std::string& section);
std::set<std::string> simulatedKrcConfigKeys(const std::string& section);

struct SimulatedKrcStatus {
  std::uint64_t cycles = 0;
  std::uint64_t msr_sent = 0;
  std::uint64_t msr_dropped = 0;  // by the loss fault or while silent
  std::uint64_t cmd_received = 0;
  std::uint64_t cmd_dropped = 0;   // by the loss fault
  std::uint64_t answered = 0;      // MSRs answered within their cycle
  std::uint64_t late_answers = 0;  // CMDs that arrived after their cycle ended
  std::uint64_t decode_errors = 0;
  std::uint64_t foreign_packets = 0;  // datagrams from an address other than the remote
  std::uint64_t overruns = 0;         // cycles the simulator itself started late (> 1 period)
  std::uint64_t starts = 0;           // friStart calls that entered command mode
  std::uint64_t stops = 0;            // friStop calls
  std::uint64_t fallbacks = 0;        // KRC-initiated drops to monitor mode
  std::uint64_t command_errors = 0;   // non-finite commands / flag changes in command mode
  FriState state = FriState::kMonitor;
  FriQuality quality = FriQuality::kUnacceptable;
  IntfStatistics stat;
  double time_s = 0.0;
  robot::JointVector q_rad = robot::JointVector::Zero();
  robot::JointVector qd_radps = robot::JointVector::Zero();   // the simulated arm's joint velocity
  robot::JointVector q_cmd_rad = robot::JointVector::Zero();  // the command applied last cycle
  robot::JointVector tau_ext_Nm = robot::JointVector::Zero();
  std::uint32_t cmd_flags = 0;
  std::uint16_t last_sequence = 0;
};

class SimulatedKrc {
 public:
  /// Binds the UDP socket (throws host::SystemError / host::Error).
  SimulatedKrc(const SimulatedKrcConfig& config, const robot::ArmModel& model);
  ~SimulatedKrc();
  SimulatedKrc(const SimulatedKrc&) = delete;
  SimulatedKrc& operator=(const SimulatedKrc&) = delete;

  void start();  // friOpen: monitor mode, sending MSRs
  void stop();   // stops the thread (idempotent)

  [[nodiscard]] std::uint16_t localPort() const { return socket_.localPort(); }
  [[nodiscard]] const SimulatedKrcConfig& config() const { return config_; }
  [[nodiscard]] const robot::ArmModel& model() const { return model_; }

  // Thread-safe injections (take effect at the next cycle).
  /// External wrench at the tool origin, expressed in the base: [f; τ] (N, Nm).
  void setExternalWrench(const robot::Wrench& F_base_tool);
  void setSilent(bool silent);  // a KRC that stops sending (keeps simulating)
  void setMsrLoss(double probability);
  void setCmdLoss(double probability);
  void setMsrDelay(double delay_s);
  void setDrivesPowered(bool powered);
  /// Operator actions for Handshake::kNone (a KRL program of one's own): friStart / friStop.
  void operatorStart();
  void operatorStop();

  [[nodiscard]] SimulatedKrcStatus status() const;
  /// Polls (non-RT) until the KRC reports `state` or timeout_s passes.
  bool waitForState(FriState state, double timeout_s) const;

 private:
  struct Impl;
  void run();

  SimulatedKrcConfig config_;
  robot::ArmModel model_;
  UdpSocket socket_;
  UdpEndpoint remote_;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> silent_{false};
  std::atomic<bool> powered_{true};
  std::atomic<double> msr_loss_{0.0};
  std::atomic<double> cmd_loss_{0.0};
  std::atomic<double> msr_delay_s_{0.0};
  std::atomic<int> operator_request_{0};  // +1 start, −1 stop
  host::Seqlock<robot::Wrench> wrench_;
  host::Seqlock<SimulatedKrcStatus> status_;
};

/// Several simulated KRCs (one per arm) from one configuration: section `fri_sim` key
/// `arms = palm, finger` names the per-arm sections `fri_sim.<arm>`.
class FriSimulator {
 public:
  FriSimulator(const host::Config& cfg, const std::vector<std::string>& arm_filter = {});
  void start();
  void stop();
  [[nodiscard]] std::vector<SimulatedKrc*> arms();

 private:
  std::vector<std::unique_ptr<SimulatedKrc>> arms_;
};

}  // namespace selftouch::fri
