// The SocketCAN transport (docs/can.md): one node's stream on a CAN interface, decoded into the
// sensor client's samples, and its replay from a `candump -L` log.
//
//   can://IFACE[/NODE][?filter=0|1&fd=0|1&period_us=P]
//       live: raw socket on IFACE (CAN FD enabled where the MTU allows), kernel filters on NODE's
//       feature, time-sync, reply and health ids (filter=0 receives everything, so frames of other
//       ids are counted as foreign), error frames, SO_TIMESTAMP. NODE defaults to 0. The transport
//       reopens the socket by itself when the interface goes down or away (LinkState kDisconnected,
//       then kConnected) and reports bus-off as kDisconnected until the controller restarts.
//   candump://FILE[?node=N&iface=IFACE&realtime=1]
//       replay of a candump log through the same decoder; by default as fast as possible,
//       realtime=1 paces frames by their timestamps. Ends with LinkState kEnded.
//
// Recording: every received frame is also handed to TransportSink::onCapture as its candump -L
// line (text, with '\n'), so a recorder that stores capture bytes writes a candump log.
//
// Threads: as transport.hpp. canCounters()/kernelDrops() may be called from any thread.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "selftouch/transport/can_decoder.hpp"
#include "selftouch/transport/can_log.hpp"
#include "selftouch/transport/can_socket.hpp"
#include "selftouch/transport/transport.hpp"

namespace selftouch::host {

struct CanUri {
  enum class Kind : std::uint8_t { kLive, kReplay } kind = Kind::kLive;
  std::string iface;  // live: interface; replay: only records of this interface (empty: all)
  std::string file;   // replay: the log
  std::uint8_t node = 0;
  bool filter = true;     // live: kernel filters on the node's ids
  bool fd = true;         // live: enable CAN FD frames
  bool realtime = false;  // replay: pace by timestamps
  double period_us = 526.0;
};
/// Parses can:// and candump:// URIs; throws DeviceError naming the URI and the bad part.
CanUri parseCanUri(const std::string& uri);

/// Everything a CAN transport counts (a snapshot).
struct CanTransportCounters {
  CanStreamCounters stream;
  std::uint64_t kernel_drops = 0;   // frames the kernel dropped for our socket (SO_RXQ_OVFL)
  std::uint64_t send_failures = 0;  // commands the socket refused (queue full, interface down)
  std::uint64_t reconnects = 0;
  std::uint64_t replay_bad_lines = 0;
};

class CanTransport final : public Transport {
 public:
  explicit CanTransport(const std::string& uri);
  ~CanTransport() override;

  [[nodiscard]] std::string uri() const override { return uri_; }
  void start(TransportSink& sink) override;
  void stop() noexcept override;
  CommandReply command(const Command& command, std::chrono::milliseconds timeout) override;
  DeviceInfo deviceInfo(std::chrono::milliseconds timeout) override;
  [[nodiscard]] TransportCounters counters() const override;

  [[nodiscard]] CanTransportCounters canCounters() const;
  [[nodiscard]] const CanUri& parsed() const { return parsed_; }

 private:
  class Adapter;
  void liveLoop();
  void replayLoop();
  std::unique_ptr<CanSocket> openSocket() const;
  void publishCounters();

  std::string uri_;
  CanUri parsed_;
  TransportSink* sink_ = nullptr;
  std::unique_ptr<Adapter> adapter_;
  std::unique_ptr<CanStreamDecoder> decoder_;
  std::unique_ptr<CanSocket> socket_;  // live; replaced only by the receive thread after start()
  std::shared_ptr<CandumpReader> replay_reader_;
  std::mutex socket_mutex_;  // guards socket_ replacement vs. command() sends
  std::thread thread_;
  std::atomic<bool> stop_{false};

  // Command/reply hand-off between command() callers and the receive thread.
  std::mutex command_mutex_;  // one command at a time
  std::mutex reply_mutex_;
  std::condition_variable reply_cv_;
  bool waiting_ = false;
  std::uint8_t waiting_sequence_ = 0;
  std::uint8_t waiting_opcode_ = 0;
  bool replied_ = false;
  wire::Reply reply_{};
  std::int64_t reply_time_ns_ = 0;
  std::uint32_t last_reply_detail_ = 0;
  std::uint8_t next_sequence_ = 1;

  mutable std::mutex counters_mutex_;
  CanTransportCounters counters_{};
  std::atomic<bool> connected_{false};
};

/// Registers "can" and "candump" with the registry (called by registerBuiltinTransports).
void registerCanTransports(TransportRegistry& registry);

}  // namespace selftouch::host
