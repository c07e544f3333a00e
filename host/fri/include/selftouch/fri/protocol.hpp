// KUKA LWR 4 Fast Research Interface (FRI 1.x, "1.0.4101.8198") datagrams, field by field as in
// docs/fri.md and the shared fact sheet fri-lwr4.md §2.
//
//   MSR (KRC → remote): 916 bytes, datagramId 0x2006.
//   CMD (remote → KRC): 376 bytes, datagramId 0x1005.
//
// All multi-byte fields are little endian, floats are IEEE-754 binary32, no padding beyond the
// explicit `fill` field. encode*/decode* read and write every field explicitly (never a memcpy of a
// struct), over caller-owned buffers; they never allocate and never throw (real-time safe).
//
// The structs below mirror the wire, with the wire's units and conventions unchanged:
//   - jacobian: 6×7 row-major, rows [X Y Z RZ RY RX] (note: rotations reversed vs ours);
//   - estExtTcpFT / addTcpFT: [Fx Fy Fz Tz Ty Tx];
//   - cart frames: 3×4 row-major [R | p].
// Conversions to the robot layer's conventions live in fri/convert.hpp.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "selftouch/status.hpp"

namespace selftouch::fri {

inline constexpr std::size_t kMsrSize = 916;
inline constexpr std::size_t kCmdSize = 376;
inline constexpr std::uint16_t kDatagramIdMsr = 0x2006;
inline constexpr std::uint16_t kDatagramIdCmd = 0x1005;
inline constexpr int kJoints = 7;                     // LBR_MNJ
inline constexpr int kUserSize = 16;                  // FRI_USER_SIZE
inline constexpr int kCartFrameDim = 12;              // FRI_CART_FRM_DIM
inline constexpr int kCartVec = 6;                    // FRI_CART_VEC
inline constexpr std::uint16_t kDefaultPort = 49938;  // FRI_DEFAULT_SERVER_PORT

/// FRI_STATE (wire: u16; −1 is 0xFFFF).
enum class FriState : std::int16_t { kInvalid = -1, kOff = 0, kMonitor = 1, kCommand = 2 };
/// FRI_QUALITY (wire: u16).
enum class FriQuality : std::int16_t { kInvalid = -1, kUnacceptable = 0, kBad = 1, kOk = 2, kPerfect = 3 };
/// FRI_CTRL, msr.robot.control.
enum class FriControl : std::uint16_t { kOther = 0, kPosition = 1, kCartImpedance = 2, kJointImpedance = 3 };

const char* toString(FriState s);
const char* toString(FriQuality q);

/// cmd.cmdFlags bits (FRI_CMD_*).
namespace cmd_flags {
inline constexpr std::uint32_t kJntPos = 0x0001;
inline constexpr std::uint32_t kJntVel = 0x0002;  // "currently not supported" by the KRC
inline constexpr std::uint32_t kJntTrq = 0x0004;
inline constexpr std::uint32_t kJntStiff = 0x0010;
inline constexpr std::uint32_t kJntDamp = 0x0020;
inline constexpr std::uint32_t kCartPos = 0x0100;
inline constexpr std::uint32_t kCartVel = 0x0200;  // "currently not supported"
inline constexpr std::uint32_t kTcpFt = 0x0400;
inline constexpr std::uint32_t kCartStiff = 0x1000;
inline constexpr std::uint32_t kCartDamp = 0x2000;
/// The flag sets the public stacks use per controller (Stanford SetControlScheme, OROCOS).
inline constexpr std::uint32_t kPositionControl = kJntPos;
inline constexpr std::uint32_t kJointImpedanceControl = kJntPos | kJntTrq | kJntStiff | kJntDamp;
inline constexpr std::uint32_t kCartImpedanceControl = kCartPos | kTcpFt | kCartStiff | kCartDamp;
}  // namespace cmd_flags

struct Header {  // tFriHeader, 8 bytes
  std::uint16_t send_seq_count = 0;
  std::uint16_t refl_seq_count = 0;
  std::uint16_t packet_size = 0;
  std::uint16_t datagram_id = 0;
};

struct KrlData {  // tFriKrlData, 132 bytes. MSR: $FRI_TO_*; CMD: $FRI_FRM_*. KRL index k ↔ C index k−1.
  std::array<float, kUserSize> real_data{};
  std::array<std::int32_t, kUserSize> int_data{};
  std::uint16_t bool_data = 0;  // bit i ↔ KRL [i+1]
  std::uint16_t fill = 0;
};

struct IntfStatistics {  // tFriIntfStatistics, 20 bytes: averages over the last 100 packets
  float answer_rate = 0.0F;
  float latency_s = 0.0F;
  float jitter_s = 0.0F;
  float miss_rate = 0.0F;
  std::uint32_t miss_counter = 0;
};

struct IntfState {  // tFriIntfState, 40 bytes
  float timestamp_s = 0.0F;
  FriState state = FriState::kOff;
  FriQuality quality = FriQuality::kUnacceptable;
  float desired_msr_sample_time_s = 0.0F;
  float desired_cmd_sample_time_s = 0.0F;
  float safety_limits = 0.0F;
  IntfStatistics stat;
};

struct RobotState {  // tFriRobotState, 36 bytes
  std::uint16_t power = 0;
  FriControl control = FriControl::kOther;
  std::uint16_t error = 0;
  std::uint16_t warning = 0;
  std::array<float, kJoints> temperature{};
};

struct RobotData {  // tFriRobotData, 700 bytes
  std::array<float, kJoints> msr_jnt_pos{};
  std::array<float, kCartFrameDim> msr_cart_pos{};
  std::array<float, kJoints> cmd_jnt_pos{};
  std::array<float, kJoints> cmd_jnt_pos_fri_offset{};
  std::array<float, kCartFrameDim> cmd_cart_pos{};
  std::array<float, kCartFrameDim> cmd_cart_pos_fri_offset{};
  std::array<float, kJoints> msr_jnt_trq{};
  std::array<float, kJoints> est_ext_jnt_trq{};
  std::array<float, kCartVec> est_ext_tcp_ft{};
  std::array<float, kCartVec * kJoints> jacobian{};
  std::array<float, kJoints * kJoints> mass_matrix{};
  std::array<float, kJoints> gravity{};
};

struct MsrPacket {  // tFriMsrData
  Header head;
  KrlData krl;
  IntfState intf;
  RobotState robot;
  RobotData data;
};

struct RobotCommand {  // tFriRobotCommand, 236 bytes
  std::uint32_t cmd_flags = 0;
  std::array<float, kJoints> jnt_pos{};
  std::array<float, kCartFrameDim> cart_pos{};
  std::array<float, kJoints> add_jnt_trq{};
  std::array<float, kCartVec> add_tcp_ft{};
  std::array<float, kJoints> jnt_stiffness{};
  std::array<float, kJoints> jnt_damping{};
  std::array<float, kCartVec> cart_stiffness{};
  std::array<float, kCartVec> cart_damping{};
};

struct CmdPacket {  // tFriCmdData
  Header head;
  KrlData krl;
  RobotCommand cmd;
};

/// Byte offsets from the packet start (fri-lwr4.md §2; checked by the golden tests).
namespace offsets {
inline constexpr std::size_t kHead = 0;
inline constexpr std::size_t kKrl = 8;
inline constexpr std::size_t kKrlInt = 72;
inline constexpr std::size_t kKrlBool = 136;
inline constexpr std::size_t kIntf = 140;
inline constexpr std::size_t kStat = 160;
inline constexpr std::size_t kRobotState = 180;
inline constexpr std::size_t kRobotData = 216;
inline constexpr std::size_t kCmd = 140;
}  // namespace offsets

/// Writes the 916 bytes of `msr` exactly as given (head fields included, nothing is filled in).
void encodeMsr(const MsrPacket& msr, std::span<std::uint8_t, kMsrSize> out);
/// Writes the 376 bytes of `cmd` exactly as given.
void encodeCmd(const CmdPacket& cmd, std::span<std::uint8_t, kCmdSize> out);

/// Decodes a received datagram. kDataLoss: wrong length; kUnimplemented: datagramId is not MSR
/// (another FRI version); kInvalidArgument: packetSize field disagrees with the length. On error
/// `out` is left untouched (never half-written).
Status decodeMsr(std::span<const std::uint8_t> in, MsrPacket& out);
Status decodeCmd(std::span<const std::uint8_t> in, CmdPacket& out);

/// Modular distance a − b of two uint16 sequence counters, in [−32768, 32767] (65535 → 0 is +1).
constexpr int seqDelta(std::uint16_t a, std::uint16_t b) {
  return static_cast<std::int16_t>(static_cast<std::uint16_t>(a - b));
}

}  // namespace selftouch::fri
