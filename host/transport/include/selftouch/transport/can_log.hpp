// SocketCAN frames as the host sees them, and the `candump -L` log format of can-utils
// (docs/can.md, "Recording"), so recordings open in candump/canplayer/log2asc and logs captured with
// `candump -L` replay through selftouch.
//
// One line per frame:   (SSSSSSSSSS.UUUUUU) IFACE FRAME
//   classic data   123#DEADBEEF         11-bit id: 3 hex digits; 29-bit id: 8 hex digits
//   remote         123#R  or 123#R4     (optional DLC digit)
//   CAN FD         123##5001122...      first digit after ## = FD flags (BRS 1, ESI 2, FDF 4)
//   error frame    20000080#0000...     id with CAN_ERR_FLAG (0x20000000), 8 hex digits
// The parser also accepts '.' between data bytes (cansend syntax) and a trailing "_D" classic DLC
// (len8_dlc, 9..F), and ignores text after the frame (newer candump's " R"/" T" direction markers).
//
// Threads: everything here is plain value code, no shared state. Errors: parse functions return
// false with a reason; CandumpWriter/CandumpReader throw SystemError / ConfigError naming the file.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

#include "selftouch/host/atomic_file.hpp"

namespace selftouch::host {

/// A CAN frame as SocketCAN carries it: classic (len 0..8), CAN FD (len 0..64) or an error frame.
struct SocketCanFrame {
  std::uint32_t id = 0;       // 11-bit or 29-bit identifier (no flag bits); error class for errors
  bool extended = false;      // 29-bit id (CAN_EFF_FLAG)
  bool remote = false;        // remote transmission request (classic only)
  bool error = false;         // error frame (CAN_ERR_FLAG); `id` holds the CAN_ERR_* class bits
  bool fd = false;            // CAN FD frame
  std::uint8_t fd_flags = 0;  // CANFD_BRS 0x01, CANFD_ESI 0x02, CANFD_FDF 0x04
  std::uint8_t len = 0;       // payload bytes (classic: also the DLC; remote: requested DLC)
  std::uint8_t len8_dlc = 0;  // classic frames with len 8 only: raw DLC 9..15, else 0
  std::array<std::uint8_t, 64> data{};
  bool operator==(const SocketCanFrame&) const = default;
};

/// One line of a candump log.
struct CandumpRecord {
  std::int64_t time_us = 0;  // wall-clock receive time (SO_TIMESTAMP), µs since the Unix epoch
  std::string iface;
  SocketCanFrame frame;
  bool operator==(const CandumpRecord&) const = default;
};

/// Bits a classic frame occupies on the bus, exactly: SOF, arbitration, control, data and CRC-15
/// with their stuff bits, then CRC delimiter, ACK slot and delimiter, EOF (7) and intermission (3).
/// 111 + stuff bits for a standard 8-byte data frame (at most 135). 0 for CAN FD and error frames.
std::uint32_t canFrameBits(const SocketCanFrame& frame);

/// "123#DEADBEEF" etc. (the FRAME field alone).
std::string formatCanFrame(const SocketCanFrame& frame);
/// The whole log line without the newline: "(1797122200.611852) vcan0 123#DEADBEEF".
std::string formatCandumpLine(const CandumpRecord& record);

/// Parses the FRAME field. On failure returns false and, if `error` is set, says why.
bool parseCanFrame(std::string_view text, SocketCanFrame& out, std::string* error = nullptr);
/// Parses a log line (without or with trailing newline / CR). Blank lines and lines starting with
/// '#' are not records: they return false with an empty error.
bool parseCandumpLine(std::string_view line, CandumpRecord& out, std::string* error = nullptr);

/// Writes a candump log atomically (AtomicFile): the file appears complete at commit() or never.
class CandumpWriter {
 public:
  explicit CandumpWriter(std::string path) : file_(std::move(path)) {}
  void write(const CandumpRecord& record);
  void commit() { file_.commit(); }
  [[nodiscard]] std::uint64_t records() const { return records_; }
  [[nodiscard]] const std::string& path() const { return file_.path(); }

 private:
  AtomicFile file_;
  std::uint64_t records_ = 0;
  std::string line_;
};

/// Reads a candump log record by record. Malformed lines are counted and skipped (a log edited by
/// hand or cut off mid-line still replays); lastError() describes the latest one with its line number.
class CandumpReader {
 public:
  /// Throws SystemError naming the file when it cannot be opened.
  explicit CandumpReader(const std::string& path);
  CandumpReader(const CandumpReader&) = delete;
  CandumpReader& operator=(const CandumpReader&) = delete;
  ~CandumpReader();

  /// The next record, or nullopt at the end of the file.
  std::optional<CandumpRecord> next();
  [[nodiscard]] std::uint64_t badLines() const { return bad_lines_; }
  [[nodiscard]] const std::string& lastError() const { return last_error_; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t line_number_ = 0;
  std::uint64_t bad_lines_ = 0;
  std::string last_error_;
  std::string line_;
};

}  // namespace selftouch::host
