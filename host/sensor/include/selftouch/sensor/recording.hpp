// The selftouch stream recording format (".strec"; docs/usb.md, "Recorded-file format").
//
// A recording keeps the link's bytes exactly as the host received them (USB bulk IN payload: the
// common/wire message stream, including anything corrupt), in chunks stamped with the host's
// CLOCK_MONOTONIC time, so a replay runs the real decoder on the real bytes and reproduces the
// statistics (drops, CRC errors, latency) of the original session. All integers little-endian.
//
//   header, 32 bytes
//     0  8  magic        "STREC\0\r\n"
//     8  2  version      1
//    10  2  header_size  32
//    12  1  link         1 = USB stream (common/wire USB messages)
//    13  3  reserved     0
//    16  8  start_ns     host monotonic time when recording started
//    24  8  reserved     0
//   chunks, repeated
//     0  4  size         n, 1..kMaxChunkBytes
//     4  8  host_ns      host monotonic time of reception
//    12  n  bytes
//   footer, 24 bytes (its presence proves the file is complete)
//     0  4  marker       0xFFFFFFFF
//     4  4  reserved     0
//     8  8  chunks       number of chunks
//    16  8  bytes        sum of the chunks' n
//
// Files are written through AtomicFile: a recording is either complete (with its footer) or absent.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "selftouch/host/atomic_file.hpp"

namespace selftouch::host {

inline constexpr char kRecordingMagic[8] = {'S', 'T', 'R', 'E', 'C', '\0', '\r', '\n'};
inline constexpr std::uint16_t kRecordingVersion = 1;
inline constexpr std::size_t kRecordingHeaderBytes = 32;
inline constexpr std::size_t kRecordingChunkHeaderBytes = 12;
inline constexpr std::size_t kRecordingFooterBytes = 24;
inline constexpr std::uint32_t kRecordingFooterMarker = 0xFFFFFFFFu;
inline constexpr std::uint32_t kMaxChunkBytes = 1u << 20;
inline constexpr std::uint8_t kRecordingLinkUsbStream = 1;

struct RecordedChunk {
  std::int64_t host_ns = 0;
  std::vector<std::uint8_t> bytes;
};

/// Writes a recording. Thread-compatible (one writer). Throws SystemError on I/O failure.
class RecordingWriter {
 public:
  RecordingWriter(const std::string& path, std::int64_t start_ns,
                  std::uint8_t link = kRecordingLinkUsbStream);
  void append(std::span<const std::uint8_t> bytes, std::int64_t host_ns);
  /// Writes the footer and renames the file into place. Without commit() nothing is left behind.
  void commit();
  [[nodiscard]] std::uint64_t chunks() const { return chunks_; }
  [[nodiscard]] std::uint64_t bytes() const { return bytes_; }
  [[nodiscard]] const std::string& path() const { return file_.path(); }

 private:
  AtomicFile file_;
  std::uint64_t chunks_ = 0;
  std::uint64_t bytes_ = 0;
};

struct Recording {
  std::uint8_t link = kRecordingLinkUsbStream;
  std::int64_t start_ns = 0;
  std::vector<RecordedChunk> chunks;
  std::uint64_t bytes = 0;
};

/// Reads a whole recording; throws ConfigError naming the file and the offset for a bad magic, an
/// unknown version, a truncated file (no footer) or a footer that disagrees with the chunks.
Recording readRecording(const std::string& path);

}  // namespace selftouch::host
