// The host HAL: in-memory implementations of every hal:: interface, owned by one SimBoard.
//
// The simulation (tests, `selftouch fil`, the closed-loop simulator) plays both the silicon and the
// host: it sets the clock, delivers scan frames row by row as the ADC/DMA interrupt would
// (SimScanDriver::deliver), reads what the firmware wrote to the USB bulk IN and CAN links, and
// writes commands into bulk OUT / the CAN bus. Single-threaded: the "interrupt" runs inside
// deliver(). Buffers are allocated once at construction; nothing allocates per frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "selftouch/hal/board.hpp"

namespace selftouch::fwsim {

class SimClock final : public hal::Clock {
 public:
  [[nodiscard]] std::uint64_t nowUs() const override { return now_us_; }
  void set(std::uint64_t t_us) { now_us_ = t_us; }
  void advance(std::uint64_t dt_us) { now_us_ += dt_us; }

 private:
  std::uint64_t now_us_ = 0;
};

class SimScanDriver final : public hal::ScanDriver {
 public:
  [[nodiscard]] Status start(const hal::ScanTiming& timing, hal::ScanSink& sink) override;
  void stop() override { sink_ = nullptr; }
  [[nodiscard]] bool running() const { return sink_ != nullptr; }
  [[nodiscard]] std::uint32_t starts() const { return starts_; }

  /// Plays one frame's interrupts: rows in timing.row_order, columns in timing.column_order, the
  /// k-th row stamped t_us + k·(frame_period/16). Does nothing while stopped (returns false).
  bool deliver(const geometry::TaxelFrame& frame, std::uint64_t t_us);
  /// Plays a single row (fault injection: missing or repeated rows).
  bool deliverRow(int row, const geometry::TaxelFrame& frame, std::uint64_t t_us);

 private:
  hal::ScanTiming timing_{};
  hal::ScanSink* sink_ = nullptr;
  std::uint32_t starts_ = 0;
};

/// Bulk IN is a byte FIFO of fixed capacity (the endpoint buffer + what the host has not read yet):
/// write() fails with kResourceExhausted when a message does not fit, like the USB stack's.
class SimUsbLink final : public hal::UsbLink {
 public:
  explicit SimUsbLink(std::size_t tx_capacity = 64 * 1024, std::size_t rx_capacity = 16 * 1024);

  [[nodiscard]] bool connected() const override { return connected_; }
  [[nodiscard]] Status write(const std::uint8_t* data, std::size_t size) override;
  [[nodiscard]] std::size_t writeSpace() const override { return tx_.size() - tx_len_; }
  [[nodiscard]] std::size_t writeCapacity() const override { return tx_.size(); }
  [[nodiscard]] std::size_t read(std::uint8_t* out, std::size_t capacity) override;

  // Host side.
  void setConnected(bool connected) { connected_ = connected; }
  /// Moves everything written so far into `out` (appends); returns the byte count.
  std::size_t takeTx(std::vector<std::uint8_t>& out);
  /// Hands the written bytes to `fn(std::span<const std::uint8_t>)` and empties the FIFO.
  template <typename Fn>
  void drainTx(Fn&& fn) {
    if (tx_len_ == 0) return;
    fn(std::span<const std::uint8_t>(tx_.data(), tx_len_));
    tx_len_ = 0;
  }
  [[nodiscard]] std::size_t txPending() const { return tx_len_; }
  /// Host → device bytes (bulk OUT). False when the RX buffer cannot take them all (nothing taken).
  bool hostWrite(std::span<const std::uint8_t> bytes);

 private:
  std::vector<std::uint8_t> tx_;
  std::size_t tx_len_ = 0;
  std::vector<std::uint8_t> rx_;
  std::size_t rx_head_ = 0;
  std::size_t rx_len_ = 0;
  bool connected_ = true;
};

/// A CAN controller with `mailboxes` TX mailboxes on a bus of `bitrate`: a frame occupies the bus
/// for its worst-case stuffed length (135 bits for 8 data bytes, standard id); a mailbox frees when
/// its frame has left. Sent frames are logged for the host side (bounded; the oldest are overwritten
/// and counted when the host does not read).
class SimCanLink final : public hal::CanLink {
 public:
  SimCanLink(const hal::Clock& clock, std::uint32_t bitrate = 1000000, int mailboxes = 3,
             std::size_t log_capacity = 4096);

  [[nodiscard]] Status send(const hal::CanFrame& frame) override;
  [[nodiscard]] bool receive(hal::CanFrame& out) override;

  // Host / bus side.
  void setBusOff(bool off) { bus_off_ = off; }
  /// Frames that have left the controller (completed on the bus by now), oldest first; appends.
  std::size_t takeSent(std::vector<hal::CanFrame>& out);
  /// A frame from another node (e.g. a host command). False when the RX FIFO is full.
  bool inject(const hal::CanFrame& frame);
  [[nodiscard]] std::uint64_t lostLogEntries() const { return lost_; }
  /// Bits the bus carried (for a bus-load figure).
  [[nodiscard]] std::uint64_t busBits() const { return bus_bits_; }

 private:
  void settle();
  const hal::Clock& clock_;
  std::uint32_t bitrate_;
  int mailboxes_;
  std::vector<hal::CanFrame> pending_;          // in mailboxes, not yet on the bus
  std::vector<std::uint64_t> pending_done_us_;  // completion time of each pending frame
  std::uint64_t bus_free_us_ = 0;
  std::vector<hal::CanFrame> log_;
  std::size_t log_head_ = 0;
  std::size_t log_len_ = 0;
  std::vector<hal::CanFrame> rx_;
  std::size_t rx_head_ = 0;
  std::size_t rx_len_ = 0;
  std::uint64_t lost_ = 0;
  std::uint64_t bus_bits_ = 0;
  bool bus_off_ = false;
};

class SimSettingsStore final : public hal::SettingsStore {
 public:
  explicit SimSettingsStore(std::size_t capacity = 4096) : capacity_(capacity) { blob_.reserve(capacity); }
  [[nodiscard]] std::size_t capacity() const override { return capacity_; }
  [[nodiscard]] Status load(std::uint8_t* out, std::size_t out_capacity, std::size_t& size) override;
  [[nodiscard]] Status store(const std::uint8_t* data, std::size_t size) override;

  [[nodiscard]] bool empty() const { return !has_blob_; }
  [[nodiscard]] std::span<const std::uint8_t> blob() const { return blob_; }
  /// Host side: replaces the "flash" content (e.g. a blob made by the calibration procedure, or a
  /// corrupted one for tests).
  void setBlob(std::span<const std::uint8_t> bytes);
  void erase() {
    has_blob_ = false;
    blob_.clear();
  }
  [[nodiscard]] std::uint32_t stores() const { return stores_; }
  void failNextStore() { fail_next_ = true; }

 private:
  std::size_t capacity_;
  std::vector<std::uint8_t> blob_;
  bool has_blob_ = false;
  bool fail_next_ = false;
  std::uint32_t stores_ = 0;
};

class SimWatchdog final : public hal::Watchdog {
 public:
  void kick() override { ++kicks_; }
  [[nodiscard]] std::uint64_t kicks() const { return kicks_; }

 private:
  std::uint64_t kicks_ = 0;
};

class SimBootloader final : public hal::Bootloader {
 public:
  void enter() override { ++entries_; }
  [[nodiscard]] std::uint32_t entries() const { return entries_; }

 private:
  std::uint32_t entries_ = 0;
};

/// All of the above, wired into one hal::Board.
struct SimBoard {
  SimClock clock;
  SimScanDriver scan;
  SimUsbLink usb;
  SimCanLink can{clock};
  SimSettingsStore settings;
  SimWatchdog watchdog;
  SimBootloader bootloader;

  [[nodiscard]] hal::Board board() {
    return hal::Board{scan, clock, usb, can, settings, watchdog, bootloader};
  }
};

}  // namespace selftouch::fwsim
