#include "selftouch/fri/handshake.hpp"

#include "selftouch/host/error.hpp"

namespace selftouch::fri {
namespace {
// Stanford FRIControl.src: $FRI_FRM_INT[15] strategy, [16] command; $FRI_TO_INT[16] ack.
constexpr std::size_t kStanfordStrategy = 14;
constexpr std::size_t kStanfordCommand = 15;
constexpr std::size_t kStanfordAck = 15;
constexpr std::int32_t kStanfordStart = 10;
constexpr std::int32_t kStanfordStop = 20;
constexpr std::int32_t kStanfordAckMonitor = 10;
constexpr std::int32_t kStanfordAckStarted = 20;
constexpr std::int32_t kStanfordAckClosed = 30;
// CentroEPiaggio ros_control.src: $FRI_FRM_INT[1] strategy, [2] start/stop; $FRI_TO_INT[2] ack.
constexpr std::size_t kCentroStrategy = 0;
constexpr std::size_t kCentroCommand = 1;
constexpr std::size_t kCentroAck = 1;

bool validStrategy(std::int32_t v) { return v == 10 || v == 20 || v == 30; }
}  // namespace

Handshake parseHandshake(const std::string& text) {
  if (text == "stanford") return Handshake::kStanford;
  if (text == "centroepiaggio") return Handshake::kCentroEPiaggio;
  if (text == "none") return Handshake::kNone;
  throw host::Error("unknown FRI handshake '" + text + "' (expected stanford, centroepiaggio or none)");
}

const char* toString(Handshake h) {
  switch (h) {
    case Handshake::kStanford:
      return "stanford";
    case Handshake::kCentroEPiaggio:
      return "centroepiaggio";
    case Handshake::kNone:
      return "none";
  }
  return "unknown";
}

KrlStrategy parseStrategy(const std::string& text) {
  if (text == "position") return KrlStrategy::kPosition;
  if (text == "joint_impedance") return KrlStrategy::kJointImpedance;
  if (text == "cartesian_impedance") return KrlStrategy::kCartImpedance;
  throw host::Error("unknown control strategy '" + text +
                    "' (expected position, joint_impedance or cartesian_impedance)");
}

const char* toString(KrlStrategy s) {
  switch (s) {
    case KrlStrategy::kPosition:
      return "position";
    case KrlStrategy::kJointImpedance:
      return "joint_impedance";
    case KrlStrategy::kCartImpedance:
      return "cartesian_impedance";
  }
  return "unknown";
}

FriControl controlForStrategy(KrlStrategy s) {
  switch (s) {
    case KrlStrategy::kPosition:
      return FriControl::kPosition;
    case KrlStrategy::kCartImpedance:
      return FriControl::kCartImpedance;
    case KrlStrategy::kJointImpedance:
      return FriControl::kJointImpedance;
  }
  return FriControl::kOther;
}

std::uint32_t flagsForStrategy(KrlStrategy s) {
  switch (s) {
    case KrlStrategy::kPosition:
      return cmd_flags::kPositionControl;
    case KrlStrategy::kCartImpedance:
      return cmd_flags::kCartImpedanceControl | cmd_flags::kJntPos;
    case KrlStrategy::kJointImpedance:
      return cmd_flags::kJointImpedanceControl;
  }
  return 0;
}

void writeRequest(Handshake h, KrlRequest request, KrlStrategy strategy, KrlData& frm) {
  const bool start = request == KrlRequest::kCommand;
  switch (h) {
    case Handshake::kStanford:
      frm.int_data[kStanfordStrategy] = static_cast<std::int32_t>(strategy);
      frm.int_data[kStanfordCommand] = start ? kStanfordStart : kStanfordStop;
      break;
    case Handshake::kCentroEPiaggio:
      frm.int_data[kCentroStrategy] = static_cast<std::int32_t>(strategy);
      frm.int_data[kCentroCommand] = start ? 1 : 0;
      break;
    case Handshake::kNone:
      break;
  }
}

KrlAck readAck(Handshake h, const KrlData& to) {
  switch (h) {
    case Handshake::kStanford: {
      const std::int32_t v = to.int_data[kStanfordAck];
      if (v == kStanfordAckMonitor) return KrlAck::kMonitorLoop;
      if (v == kStanfordAckStarted) return KrlAck::kStarted;
      if (v == kStanfordAckClosed) return KrlAck::kStopped;
      return KrlAck::kUnknown;
    }
    case Handshake::kCentroEPiaggio: {
      const std::int32_t v = to.int_data[kCentroAck];
      if (v == 10) return KrlAck::kMonitorLoop;
      if (v == 1) return KrlAck::kStarted;
      if (v == 0) return KrlAck::kStopped;
      return KrlAck::kUnknown;
    }
    case Handshake::kNone:
      return KrlAck::kUnknown;
  }
  return KrlAck::kUnknown;
}

KrlRequest readRequest(Handshake h, const KrlData& frm, KrlStrategy& strategy) {
  switch (h) {
    case Handshake::kStanford:
      if (validStrategy(frm.int_data[kStanfordStrategy])) {
        strategy = static_cast<KrlStrategy>(frm.int_data[kStanfordStrategy]);
      }
      return frm.int_data[kStanfordCommand] == kStanfordStart ? KrlRequest::kCommand : KrlRequest::kMonitor;
    case Handshake::kCentroEPiaggio:
      if (validStrategy(frm.int_data[kCentroStrategy]))
        strategy = static_cast<KrlStrategy>(frm.int_data[kCentroStrategy]);
      return frm.int_data[kCentroCommand] == 1 ? KrlRequest::kCommand : KrlRequest::kMonitor;
    case Handshake::kNone:
      return KrlRequest::kMonitor;
  }
  return KrlRequest::kMonitor;
}

void writeAck(Handshake h, KrlAck ack, KrlData& to) {
  switch (h) {
    case Handshake::kStanford:
      to.int_data[kStanfordAck] = ack == KrlAck::kStarted   ? kStanfordAckStarted
                                  : ack == KrlAck::kStopped ? kStanfordAckClosed
                                                            : kStanfordAckMonitor;
      break;
    case Handshake::kCentroEPiaggio:
      to.int_data[kCentroAck] = ack == KrlAck::kStarted ? 1 : ack == KrlAck::kStopped ? 0 : 10;
      break;
    case Handshake::kNone:
      break;
  }
}

}  // namespace selftouch::fri
