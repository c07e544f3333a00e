// Host→device commands and their replies, shared by the USB stream protocol and CAN
// (docs/protocol.md, "Commands" and "NACK reasons").
//
// Every command gets exactly one reply: an ACK, or a NACK with a reason code. Commands that produce
// data (get device info, get status) send that message first and then the ACK.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace selftouch::wire {

/// Command opcodes (one byte). Values are part of the protocol; never renumber.
enum class Opcode : std::uint8_t {
  kStart = 0x01,              // start scanning and streaming (no arguments)
  kStop = 0x02,               // stop streaming (no arguments)
  kSetMode = 0x03,            // u8 StreamMode
  kSetRawDecimation = 0x04,   // u16 N: one raw frame every N scan frames, 1..65535
  kSetThreshold = 0x05,       // u16 noise threshold, calibrated counts, 0..4095
  kTare = 0x06,               // capture the current frame as baseline (no arguments)
  kLoadCalibration = 0x07,    // load the gain/offset table from device flash (no arguments)
  kStoreCalibration = 0x08,   // write the active gain/offset table to device flash (no arguments)
  kUploadCalibration = 0x09,  // a chunk of the per-taxel gain/offset table (CalibrationChunk)
  kGetDeviceInfo = 0x0A,      // reply: a DeviceInfo message, then the ACK (no arguments)
  kResetStatistics = 0x0B,    // zero the status counters (no arguments)
  kEnterBootloader = 0x0C,    // u32 key kBootloaderKey; ACK, then detach to the DFU bootloader
  kGetStatus = 0x0D,          // reply: a Status message now, then the ACK (no arguments)
};
inline constexpr std::uint8_t kMaxOpcode = 0x0D;
constexpr bool isKnownOpcode(std::uint8_t op) { return op >= 0x01 && op <= kMaxOpcode; }

/// NACK reason codes (one byte). kNone (0) means ACK.
enum class NackReason : std::uint8_t {
  kNone = 0,                // ACK: the command was accepted
  kUnknownOpcode = 1,       // opcode not in the table
  kMalformed = 2,           // wrong payload length / DLC for this opcode, or not a command
  kBadArgument = 3,         // an argument value is out of its documented range
  kBadCrc = 4,              // integrity check failed (fields of the reply are taken from the bad frame)
  kBusy = 5,                // not allowed in the current state (e.g. store calibration while streaming)
  kUnsupportedVersion = 6,  // the command's protocol version is not this device's
};
inline constexpr std::uint8_t kMaxNackReason = 6;

/// What the device streams (kSetMode).
enum class StreamMode : std::uint8_t {
  kFeatures = 0,        // feature frames only (default)
  kFeaturesAndRaw = 1,  // feature frames every scan frame + raw frames every N-th (decimation)
  kRaw = 2,             // raw frames every N-th scan frame, no feature frames
};
inline constexpr std::uint8_t kMaxStreamMode = 2;

/// Key that kEnterBootloader must carry (bytes 'D' 'F' 'U' '!' on the wire).
inline constexpr std::uint32_t kBootloaderKey = 0x21554644u;

/// Per-taxel calibration entry. The firmware applies it to the baseline-subtracted value v as
/// calibrated = clamp(((v − offset) · gain_q12 + 2048) >> 12, 0, 4095); docs/firmware.md is the
/// authority on where in the pipeline that happens.
struct CalibrationEntry {
  std::uint16_t gain_q12 = 4096;  // unsigned Q4.12 gain, 4096 = 1.0
  std::int16_t offset = 0;        // counts, subtracted before the gain
  constexpr bool operator==(const CalibrationEntry&) const = default;
};

/// Largest chunk of one kUploadCalibration USB command (the 256-entry table takes 4 chunks).
/// Over CAN a chunk is always exactly one entry.
inline constexpr std::size_t kMaxCalibrationChunk = 64;

struct CalibrationChunk {
  std::uint8_t first_index = 0;  // taxel index (row-major r·16 + c) of entries[0]
  std::uint8_t count = 0;        // 1..kMaxCalibrationChunk; first_index + count ≤ 256
  std::array<CalibrationEntry, kMaxCalibrationChunk> entries{};
};

/// A decoded command. Only the argument of `opcode` is meaningful; the others keep their defaults.
struct Command {
  Opcode opcode = Opcode::kStart;
  StreamMode mode = StreamMode::kFeatures;  // kSetMode
  std::uint16_t raw_decimation = 1;         // kSetRawDecimation, 1..65535
  std::uint16_t threshold = 0;              // kSetThreshold, 0..4095
  std::uint32_t bootloader_key = 0;         // kEnterBootloader, must be kBootloaderKey
  CalibrationChunk chunk{};                 // kUploadCalibration
};

/// Stable lower-case names for logs and tools ("set_threshold", "bad_argument", ...); "unknown" for
/// values outside the enums.
const char* toString(Opcode opcode);
const char* toString(NackReason reason);
const char* toString(StreamMode mode);

/// Checks the arguments of a command against their documented ranges: kNone, kUnknownOpcode,
/// kMalformed (bad chunk count) or kBadArgument.
NackReason validateCommand(const Command& command);

/// Reply to a command (USB: an Ack or Nack message; CAN: a reply frame).
struct Reply {
  std::uint32_t command_sequence = 0;  // sequence number of the command answered (CAN: 8 bits)
  std::uint8_t opcode = 0;             // opcode of the command answered (raw byte: may be unknown)
  NackReason reason = NackReason::kNone;
  std::uint32_t detail = 0;  // reason-specific value, 0 unless docs/protocol.md says otherwise
  constexpr bool isAck() const { return reason == NackReason::kNone; }
  constexpr bool operator==(const Reply&) const = default;
};

}  // namespace selftouch::wire
