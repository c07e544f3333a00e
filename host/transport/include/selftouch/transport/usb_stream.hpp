// The common/wire USB message stream on the host side: decodes the device's bytes into TransportSink
// samples and runs the command → ACK/NACK protocol. Shared by every transport whose link carries that
// stream: usb:// (libusb), sim:// (the firmware in-process) and replay:// (a recording).
//
// Per connection it unwraps the 32-bit device timestamps to 64 bit, tracks each wire stream's
// sequence numbers (a gap = lost messages, reported in SampleHeader::lost_before) and notices a
// device that speaks another protocol version.
//
// Threads: onBytes/onConnected/onDisconnected from the transport's receive thread only;
// command()/deviceInfo() from any other non-real-time thread (they block up to their timeout).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <span>
#include <string>

#include "selftouch/transport/transport.hpp"
#include "selftouch/wire/stream_decoder.hpp"
#include "selftouch/wire/usb_messages.hpp"

namespace selftouch::host {

/// Converts the wire's device info into the transport-neutral one (`link` describes the link).
DeviceInfo toDeviceInfo(const wire::DeviceInfo& info, const std::string& link);

/// Maps a transport-neutral command to the wire command; false (and `reason`) if it cannot be sent.
bool toWireCommand(const Command& command, wire::Command& out);

class UsbStreamSession {
 public:
  /// Writes one encoded command frame to the link (bulk OUT); false if the link is down or the write
  /// failed / timed out.
  using SendFn = std::function<bool(std::span<const std::uint8_t> frame, std::chrono::milliseconds timeout)>;

  explicit UsbStreamSession(std::string uri) : uri_(std::move(uri)) {}

  void setSink(TransportSink* sink) { sink_ = sink; }

  // ---- receive thread ----
  /// A new connection: forgets partial frames, sequence and clock state; reports kConnected.
  void onConnected();
  /// The link went away: pending commands fail with kNotConnected; reports kDisconnected.
  void onDisconnected();
  /// Bytes as received at `host_ns`; reports onCapture, then every complete message.
  void onBytes(std::span<const std::uint8_t> bytes, std::int64_t host_ns);

  // ---- any non-real-time thread ----
  CommandReply command(const Command& command, std::chrono::milliseconds timeout, const SendFn& send);
  /// Throws DeviceError (timeout, NACK, disconnected) or ProtocolError (another protocol version).
  DeviceInfo deviceInfo(std::chrono::milliseconds timeout, const SendFn& send, const std::string& link);

  /// The protocol version of the last frame that did not match ours (0 = none seen).
  [[nodiscard]] std::uint8_t foreignVersion() const;
  [[nodiscard]] wire::DecoderStats decoderStats() const;
  /// The message for a device that speaks `version`.
  [[nodiscard]] std::string versionError(std::uint8_t version) const;

 private:
  void handleFrame(const wire::FrameView& frame, std::int64_t host_ns);
  void noteDecoderErrors();
  std::uint64_t unwrapTime(std::uint32_t timestamp_us);
  SampleHeader header(const wire::FrameView& frame, std::int64_t host_ns);

  std::string uri_;
  TransportSink* sink_ = nullptr;

  // Receive thread state.
  wire::StreamDecoder decoder_;
  wire::DecoderStats reported_{};
  std::array<SequenceTracker, wire::kDeviceStreamCount> trackers_{SequenceTracker(32), SequenceTracker(32),
                                                                  SequenceTracker(32), SequenceTracker(32)};
  bool clock_started_ = false;
  std::uint64_t last_time_us_ = 0;

  // Shared with command().
  mutable std::mutex mutex_;
  std::condition_variable replied_;
  struct Pending {
    std::uint8_t opcode = 0;
    std::int64_t sent_ns = 0;
    bool done = false;
    CommandReply reply;
  };
  std::map<std::uint32_t, Pending> pending_;  // by command sequence
  std::uint32_t next_command_sequence_ = 0;
  std::optional<wire::DeviceInfo> last_info_;
  std::uint8_t foreign_version_ = 0;
  wire::DecoderStats decoder_stats_{};
  std::uint64_t connection_ = 0;
};

}  // namespace selftouch::host
