// A fake USB device controller for host tests of the device stack, plus a tiny "host" that runs
// control and bulk transfers against it packet by packet, as a real host controller would.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <vector>

#include "selftouch/fw/usb/device.hpp"

namespace selftouch::fw::usb::testing {

using Bytes = std::vector<std::uint8_t>;

class FakeDriver final : public UsbDriver {
 public:
  struct Endpoint {
    bool open = false;
    bool stalled = false;
    std::optional<Bytes> pending;        // IN packet handed over and not yet completed
    std::optional<std::uint16_t> armed;  // OUT: max bytes armed
    EndpointType type = EndpointType::kControl;
    std::uint16_t max_packet = 0;
  };

  FakeDriver() {
    eps[0x00].open = true;
    eps[0x80].open = true;
  }

  void setAddress(std::uint8_t new_address) override { address = new_address; }
  void openEndpoint(std::uint8_t ep, EndpointType type, std::uint16_t max_packet) override {
    EXPECT_NE(epNumber(ep), 0);
    auto& e = eps[ep];
    e = Endpoint{};
    e.open = true;
    e.type = type;
    e.max_packet = max_packet;
  }
  void closeEndpoints() override {
    for (auto& [addr, e] : eps) {
      if (epNumber(addr) != 0) e = Endpoint{};
    }
  }
  void transmit(std::uint8_t ep, const std::uint8_t* data, std::uint16_t size) override {
    auto& e = eps[ep];
    EXPECT_TRUE(isIn(ep)) << "transmit on OUT ep " << int(ep);
    EXPECT_TRUE(e.open) << "transmit on closed ep " << int(ep);
    EXPECT_FALSE(e.pending.has_value()) << "second packet queued on ep " << int(ep);
    EXPECT_LE(size, kMaxPacketBytes);
    if (epNumber(ep) == 0) e.stalled = false;
    e.pending = Bytes(data, data + size);
    ++transmits;
  }
  void flush(std::uint8_t ep) override {
    eps[ep].pending.reset();
    ++flushes;
  }
  void armReceive(std::uint8_t ep, std::uint16_t max_bytes) override {
    auto& e = eps[ep];
    EXPECT_FALSE(isIn(ep));
    EXPECT_TRUE(e.open) << "arm on closed ep " << int(ep);
    if (epNumber(ep) == 0) e.stalled = false;
    e.armed = max_bytes;
  }
  void stall(std::uint8_t ep) override {
    auto& e = eps[ep];
    e.stalled = true;
    e.pending.reset();
    e.armed.reset();
    ++stalls;
  }
  void clearStall(std::uint8_t ep) override {
    eps[ep].stalled = false;
    ++clears;
  }

  std::map<std::uint8_t, Endpoint> eps;
  std::uint8_t address = 0;
  int transmits = 0;
  int stalls = 0;
  int clears = 0;
  int flushes = 0;
};

/// The host side: drives UsbDevice events like a host controller would.
class FakeHost {
 public:
  FakeHost(FakeDriver& driver, UsbDevice& device) : driver_(driver), device_(device) {}

  static Bytes setup(std::uint8_t type, std::uint8_t request, std::uint16_t value, std::uint16_t index,
                     std::uint16_t length) {
    return {type,
            request,
            static_cast<std::uint8_t>(value & 0xFF),
            static_cast<std::uint8_t>(value >> 8),
            static_cast<std::uint8_t>(index & 0xFF),
            static_cast<std::uint8_t>(index >> 8),
            static_cast<std::uint8_t>(length & 0xFF),
            static_cast<std::uint8_t>(length >> 8)};
  }

  /// A control read; nullopt when the device stalled. `packets` receives the data-stage packet sizes.
  std::optional<Bytes> controlIn(const Bytes& s, std::vector<std::size_t>* packets = nullptr) {
    const std::uint16_t length = static_cast<std::uint16_t>(s[6] | (s[7] << 8));
    device_.onSetup(s.data());
    Bytes data;
    auto& in = driver_.eps[0x80];
    if (length == 0) {  // no data stage: status stage is IN
      if (!in.pending) return std::nullopt;
      EXPECT_TRUE(in.pending->empty());
      in.pending.reset();
      device_.onInComplete(0x80);
      return data;
    }
    for (int guard = 0; guard < 100; ++guard) {
      if (in.stalled || !in.pending) return std::nullopt;
      Bytes pkt = *in.pending;
      in.pending.reset();
      if (packets != nullptr) packets->push_back(pkt.size());
      EXPECT_LE(data.size() + pkt.size(), length) << "device sent more than wLength";
      data.insert(data.end(), pkt.begin(), pkt.end());
      device_.onInComplete(0x80);
      if (pkt.size() < kMaxPacketBytes || data.size() >= length) break;
    }
    // Status stage: the host sends a ZLP OUT.
    auto& out = driver_.eps[0x00];
    EXPECT_TRUE(out.armed.has_value()) << "EP0 OUT not armed for the status stage";
    EXPECT_FALSE(in.pending.has_value()) << "device sent more data after the transfer ended";
    out.armed.reset();
    device_.onOutPacket(0x00, nullptr, 0);
    return data;
  }

  /// A control write; false when the device stalled.
  bool controlOut(const Bytes& s, const Bytes& data = {}) {
    device_.onSetup(s.data());
    auto& out = driver_.eps[0x00];
    auto& in = driver_.eps[0x80];
    std::size_t sent = 0;
    while (sent < data.size()) {
      if (out.stalled || !out.armed) return false;
      out.armed.reset();
      const std::size_t n = std::min<std::size_t>(kMaxPacketBytes, data.size() - sent);
      device_.onOutPacket(0x00, data.data() + sent, static_cast<std::uint16_t>(n));
      sent += n;
    }
    if (in.stalled || !in.pending) return false;
    EXPECT_TRUE(in.pending->empty()) << "status stage must be a ZLP";
    in.pending.reset();
    device_.onInComplete(0x80);
    return true;
  }

  /// Standard enumeration as Linux does it; returns false at the first failure.
  bool enumerate(std::uint8_t address = 7) {
    device_.onBusReset();
    if (!controlIn(setup(0x80, 6, 0x0100, 0, 64))) return false;
    device_.onBusReset();
    if (!controlOut(setup(0x00, 5, address, 0, 0))) return false;
    if (!controlIn(setup(0x80, 6, 0x0100, 0, 18))) return false;
    auto head = controlIn(setup(0x80, 6, 0x0200, 0, 9));
    if (!head || head->size() != 9) return false;
    const std::uint16_t total = static_cast<std::uint16_t>((*head)[2] | ((*head)[3] << 8));
    if (!controlIn(setup(0x80, 6, 0x0200, 0, total))) return false;
    if (!controlIn(setup(0x80, 6, 0x0300, 0, 255))) return false;
    for (int i : {2, 1, 3}) {
      if (!controlIn(setup(0x80, 6, static_cast<std::uint16_t>(0x0300 + i), 0x0409, 255))) return false;
    }
    return controlOut(setup(0x00, 9, 1, 0, 0));
  }

  /// One bulk IN transfer of up to `max_bytes` (a multiple of 64): packets until short or full.
  Bytes bulkIn(std::size_t max_bytes, std::vector<std::size_t>* packets = nullptr) {
    Bytes data;
    auto& in = driver_.eps[kStreamInEndpoint];
    while (data.size() < max_bytes && in.pending && !in.stalled) {
      Bytes pkt = *in.pending;
      in.pending.reset();
      if (packets != nullptr) packets->push_back(pkt.size());
      data.insert(data.end(), pkt.begin(), pkt.end());
      device_.onInComplete(kStreamInEndpoint);
      if (pkt.size() < kMaxPacketBytes) break;
    }
    return data;
  }

  /// One bulk OUT packet; false when the device NAKs (not armed) or stalls.
  bool bulkOutPacket(const Bytes& pkt) {
    auto& out = driver_.eps[kCommandOutEndpoint];
    if (out.stalled || !out.armed) return false;
    EXPECT_LE(pkt.size(), *out.armed);
    out.armed.reset();
    device_.onOutPacket(kCommandOutEndpoint, pkt.data(), static_cast<std::uint16_t>(pkt.size()));
    return true;
  }

 private:
  FakeDriver& driver_;
  UsbDevice& device_;
};

}  // namespace selftouch::fw::usb::testing
