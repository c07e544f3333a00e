// The KRL side of switching FRI between monitor and command mode. The remote cannot switch the
// mode itself (tFriCmdData has no mode field): a KRL program on the KRC polls the $FRI_FRM_* values
// the remote writes into cmd.krl and calls friStart()/friStop(). Two public conventions are
// implemented on both sides (client = remote request, simulator = KRL program); docs/fri.md has the
// matching KRL code.
//
// kStanford (default; Stanford FRI Library, FRIControl.src):
//   remote → KRL  $FRI_FRM_INT[15] (int_data[14]) = strategy 10 position / 20 Cartesian impedance /
//                 30 joint impedance; $FRI_FRM_INT[16] (int_data[15]) = 10 "start" (KRL sets
//                 $stiffness.strategy and calls friStart(1.0)) / 20 "stop" (friStop()).
//   KRL → remote  $FRI_TO_INT[16] (int_data[15]) = 10 monitor loop (friOpen done) / 20 friStart called.
// kCentroEPiaggio (CentroEPiaggio kuka-lwr, ros_control.src):
//   remote → KRL  $FRI_FRM_INT[1] (int_data[0]) = strategy; $FRI_FRM_INT[2] (int_data[1]) = 1 start / 0 stop.
//   KRL → remote  $FRI_TO_INT[2] (int_data[1]) = 10 init / 1 started / 0 stopped.
// kNone: the remote writes nothing; an operator's KRL program switches (the client still only
//   commands while the KRC reports command mode and the user asked for it).
#pragma once

#include <cstdint>
#include <string>

#include "selftouch/fri/protocol.hpp"

namespace selftouch::fri {

enum class Handshake : std::uint8_t { kStanford = 0, kCentroEPiaggio = 1, kNone = 2 };

/// KRL $stiffness.strategy values.
enum class KrlStrategy : std::int32_t { kPosition = 10, kCartImpedance = 20, kJointImpedance = 30 };

/// What the remote asks of the KRL program.
enum class KrlRequest : std::uint8_t { kMonitor = 0, kCommand = 1 };

/// The KRL program's acknowledgement state.
enum class KrlAck : std::uint8_t { kUnknown = 0, kMonitorLoop = 1, kStarted = 2, kStopped = 3 };

/// "stanford" | "centroepiaggio" | "none"; throws host::Error naming the text otherwise.
Handshake parseHandshake(const std::string& text);
const char* toString(Handshake h);
/// "position" | "joint_impedance" | "cartesian_impedance".
KrlStrategy parseStrategy(const std::string& text);
const char* toString(KrlStrategy s);
/// FRI_CTRL reported by the KRC for a strategy, and the cmdFlags the remote must send with it.
FriControl controlForStrategy(KrlStrategy s);
std::uint32_t flagsForStrategy(KrlStrategy s);

/// Remote side: writes the request into the CMD's KRL block (only the convention's fields).
void writeRequest(Handshake h, KrlRequest request, KrlStrategy strategy, KrlData& frm);
/// Remote side: reads the KRL program's acknowledgement from the MSR's KRL block.
KrlAck readAck(Handshake h, const KrlData& to);

/// KRL side (simulator): what the remote currently asks for; `strategy` is set when it is valid.
KrlRequest readRequest(Handshake h, const KrlData& frm, KrlStrategy& strategy);
/// KRL side (simulator): writes the acknowledgement into the MSR's KRL block.
void writeAck(Handshake h, KrlAck ack, KrlData& to);

}  // namespace selftouch::fri
