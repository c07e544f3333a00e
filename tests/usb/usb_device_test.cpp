// Host-side tests of the portable USB device stack with a fake controller driver.
#include <gtest/gtest.h>

#include <random>

#include "fake_usb_driver.hpp"

namespace selftouch::fw::usb {
namespace {

using testing::Bytes;
using testing::FakeDriver;
using testing::FakeHost;

class RecordingDetach final : public DfuDetachHandler {
 public:
  void onDfuDetach(std::uint16_t timeout_ms) override {
    ++calls;
    last_timeout_ms = timeout_ms;
  }
  int calls = 0;
  std::uint16_t last_timeout_ms = 0;
};

struct Fixture {
  explicit Fixture(UsbDeviceConfig config = {}) : device(driver, config, &detach), host(driver, device) {}
  FakeDriver driver;
  RecordingDetach detach;
  UsbDevice device;
  FakeHost host;
};

Bytes setup(std::uint8_t t, std::uint8_t r, std::uint16_t v, std::uint16_t i, std::uint16_t l) {
  return FakeHost::setup(t, r, v, i, l);
}

TEST(UsbDeviceTest, DeviceDescriptorGoldenBytes) {
  Fixture f;
  const Bytes expected = {18, 1, 0x00, 0x02, 0, 0, 0, 64, 0x09, 0x12, 0x07, 0x00, 0x00, 0x01, 1, 2, 3, 1};
  EXPECT_EQ(Bytes(f.device.deviceDescriptor(), f.device.deviceDescriptor() + kDeviceDescriptorBytes),
            expected);
}

TEST(UsbDeviceTest, ConfigurationDescriptorGoldenBytes) {
  Fixture f;
  const Bytes expected = {
      9,    2,    50,   0,    2,    1,    0,
      0x80, 50,  // configuration 1, 2 interfaces, bus-powered, 100 mA
      9,    4,    0,    0,    2,    0xFF, 0x00,
      0x01, 4,                                // interface 0: vendor, 2 endpoints, string 4
      7,    5,    0x81, 0x02, 64,   0,    0,  // EP1 IN bulk 64
      7,    5,    0x01, 0x02, 64,   0,    0,  // EP1 OUT bulk 64
      9,    4,    1,    0,    0,    0xFE, 0x01,
      0x01, 5,  // interface 1: DFU runtime, string 5
      9,    0x21, 0x09, 0xE8, 0x03, 0x00, 0x08,
      0x10, 0x01,  // DFU functional: will-detach|can-dnload, 1000 ms, 2048 B, 1.10
  };
  EXPECT_EQ(Bytes(f.device.configurationDescriptor(),
                  f.device.configurationDescriptor() + kConfigurationDescriptorBytes),
            expected);
}

TEST(UsbDeviceTest, ConfigurableIds) {
  UsbDeviceConfig config;
  config.vendor_id = 0xABCD;
  config.product_id = 0x0010;
  config.device_release_bcd = 0x0203;
  Fixture f(config);
  const std::uint8_t* d = f.device.deviceDescriptor();
  EXPECT_EQ(d[8] | (d[9] << 8), 0xABCD);
  EXPECT_EQ(d[10] | (d[11] << 8), 0x0010);
  EXPECT_EQ(d[12] | (d[13] << 8), 0x0203);
}

TEST(UsbDeviceTest, EnumerationSequenceAsLinuxDoesIt) {
  Fixture f;
  EXPECT_FALSE(f.device.connected());
  ASSERT_TRUE(f.host.enumerate(9));
  EXPECT_EQ(f.driver.address, 9);
  EXPECT_EQ(f.device.address(), 9);
  EXPECT_EQ(f.device.state(), DeviceState::kConfigured);
  EXPECT_EQ(f.device.configuration(), 1);
  EXPECT_TRUE(f.device.connected());
  EXPECT_TRUE(f.driver.eps[kStreamInEndpoint].open);
  EXPECT_EQ(f.driver.eps[kStreamInEndpoint].type, EndpointType::kBulk);
  EXPECT_EQ(f.driver.eps[kStreamInEndpoint].max_packet, 64);
  EXPECT_TRUE(f.driver.eps[kCommandOutEndpoint].open);
  EXPECT_TRUE(f.driver.eps[kCommandOutEndpoint].armed.has_value());
  EXPECT_EQ(f.device.counters().control_stalls, 0u);
}

TEST(UsbDeviceTest, FirstDeviceDescriptorReadWithEightBytes) {
  // Some hosts read only the first 8 bytes (bMaxPacketSize0) before SET_ADDRESS.
  Fixture f;
  f.device.onBusReset();
  auto d = f.host.controlIn(setup(0x80, 6, 0x0100, 0, 8));
  ASSERT_TRUE(d);
  ASSERT_EQ(d->size(), 8u);
  EXPECT_EQ((*d)[7], 64);
}

TEST(UsbDeviceTest, StringDescriptors) {
  UsbDeviceConfig config;
  config.serial = "ST0042";
  Fixture f(config);
  f.device.onBusReset();
  auto langs = f.host.controlIn(setup(0x80, 6, 0x0300, 0, 255));
  ASSERT_TRUE(langs);
  EXPECT_EQ(*langs, (Bytes{4, 3, 0x09, 0x04}));
  auto serial = f.host.controlIn(setup(0x80, 6, 0x0303, 0x0409, 255));
  ASSERT_TRUE(serial);
  EXPECT_EQ(*serial, (Bytes{14, 3, 'S', 0, 'T', 0, '0', 0, '0', 0, '4', 0, '2', 0}));
  // Some hosts read the 2-byte header first.
  auto header = f.host.controlIn(setup(0x80, 6, 0x0303, 0x0409, 2));
  ASSERT_TRUE(header);
  EXPECT_EQ(*header, (Bytes{14, 3}));
  auto dfu = f.host.controlIn(setup(0x80, 6, 0x0305, 0x0409, 255));
  ASSERT_TRUE(dfu);
  EXPECT_EQ((*dfu)[0], 2 + 2 * std::string("selftouch DFU runtime").size());
  EXPECT_FALSE(f.host.controlIn(setup(0x80, 6, 0x0306, 0x0409, 255)));  // no such string
}

TEST(UsbDeviceTest, ControlDataStageZlpRules) {
  UsbDeviceConfig config;
  config.product = "0123456789012345678901234567890";  // 31 chars → a 64-byte string descriptor
  Fixture f(config);
  f.device.onBusReset();
  std::vector<std::size_t> packets;
  // Shorter than wLength and a multiple of 64 → a ZLP ends the data stage.
  auto s = f.host.controlIn(setup(0x80, 6, 0x0302, 0x0409, 255), &packets);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->size(), 64u);
  EXPECT_EQ(packets, (std::vector<std::size_t>{64, 0}));
  // Exactly wLength → no ZLP.
  packets.clear();
  s = f.host.controlIn(setup(0x80, 6, 0x0302, 0x0409, 64), &packets);
  ASSERT_TRUE(s);
  EXPECT_EQ(packets, (std::vector<std::size_t>{64}));
  // Not a multiple → the short packet ends it.
  packets.clear();
  s = f.host.controlIn(setup(0x80, 6, 0x0200, 0, 255), &packets);
  ASSERT_TRUE(s);
  EXPECT_EQ(packets, (std::vector<std::size_t>{50}));
  // Truncated to wLength in several packets.
  packets.clear();
  s = f.host.controlIn(setup(0x80, 6, 0x0302, 0x0409, 40), &packets);
  ASSERT_TRUE(s);
  EXPECT_EQ(packets, (std::vector<std::size_t>{40}));
}

TEST(UsbDeviceTest, GetAndSetConfigurationAndInterface) {
  Fixture f;
  f.device.onBusReset();
  // Before SET_ADDRESS: GET_CONFIGURATION is not allowed in the default state.
  EXPECT_FALSE(f.host.controlIn(setup(0x80, 8, 0, 0, 1)));
  ASSERT_TRUE(f.host.enumerate());
  auto c = f.host.controlIn(setup(0x80, 8, 0, 0, 1));
  ASSERT_TRUE(c);
  EXPECT_EQ(*c, Bytes{1});
  EXPECT_FALSE(f.host.controlOut(setup(0x00, 9, 2, 0, 0)));  // no configuration 2
  auto alt = f.host.controlIn(setup(0x81, 10, 0, 0, 1));
  ASSERT_TRUE(alt);
  EXPECT_EQ(*alt, Bytes{0});
  alt = f.host.controlIn(setup(0x81, 10, 0, 1, 1));
  ASSERT_TRUE(alt);
  EXPECT_FALSE(f.host.controlIn(setup(0x81, 10, 0, 2, 1)));  // no interface 2
  EXPECT_TRUE(f.host.controlOut(setup(0x01, 11, 0, 0, 0)));
  EXPECT_TRUE(f.host.controlOut(setup(0x01, 11, 0, 1, 0)));
  EXPECT_FALSE(f.host.controlOut(setup(0x01, 11, 1, 0, 0)));  // no alternate setting 1
  // SET_CONFIGURATION(0) deconfigures.
  EXPECT_TRUE(f.host.controlOut(setup(0x00, 9, 0, 0, 0)));
  EXPECT_FALSE(f.device.connected());
  EXPECT_EQ(f.device.state(), DeviceState::kAddressed);
  EXPECT_FALSE(f.driver.eps[kStreamInEndpoint].open);
  EXPECT_FALSE(f.host.controlIn(setup(0x81, 10, 0, 0, 1)));  // interfaces exist only when configured
}

TEST(UsbDeviceTest, SetInterfaceRestartsTheStreamAtAMessageBoundary) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  Bytes stale(1000, 0x11);
  ASSERT_TRUE(f.device.write(stale.data(), stale.size()).isOk());
  ASSERT_TRUE(f.driver.eps[0x81].pending.has_value());  // a packet of stale data is with the driver
  ASSERT_TRUE(f.host.controlOut(setup(0x01, 11, 0, 0, 0)));
  EXPECT_EQ(f.driver.flushes, 1);
  EXPECT_FALSE(f.driver.eps[0x81].pending.has_value());
  EXPECT_EQ(f.device.writeSpace(), kStreamBufferBytes);
  Bytes fresh(70, 0x22);
  ASSERT_TRUE(f.device.write(fresh.data(), fresh.size()).isOk());
  EXPECT_EQ(f.host.bulkIn(4096), fresh);
}

TEST(UsbDeviceTest, GetStatus) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  EXPECT_EQ(f.host.controlIn(setup(0x80, 0, 0, 0, 2)), (Bytes{0, 0}));
  EXPECT_EQ(f.host.controlIn(setup(0x81, 0, 0, 0, 2)), (Bytes{0, 0}));
  EXPECT_EQ(f.host.controlIn(setup(0x82, 0, 0, 0x81, 2)), (Bytes{0, 0}));
  EXPECT_EQ(f.host.controlIn(setup(0x82, 0, 0, 0x00, 2)), (Bytes{0, 0}));
  EXPECT_FALSE(f.host.controlIn(setup(0x82, 0, 0, 0x82, 2)));  // no such endpoint
}

TEST(UsbDeviceTest, EndpointHaltStopsAndResumesTheStreamWithoutLoss) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  Bytes msg(200);
  for (std::size_t i = 0; i < msg.size(); ++i) msg[i] = static_cast<std::uint8_t>(i);
  ASSERT_TRUE(f.device.write(msg.data(), msg.size()).isOk());
  // One packet (0..63) is with the driver; the host halts the endpoint before taking it.
  ASSERT_TRUE(f.host.controlOut(setup(0x02, 3, 0, 0x81, 0)));
  EXPECT_TRUE(f.device.endpointHalted(0x81));
  EXPECT_TRUE(f.driver.eps[0x81].stalled);
  EXPECT_EQ(f.host.controlIn(setup(0x82, 0, 0, 0x81, 2)), (Bytes{1, 0}));
  EXPECT_TRUE(f.host.bulkIn(4096).empty());
  // More data queued while halted stays queued.
  ASSERT_TRUE(f.device.write(msg.data(), 10).isOk());
  ASSERT_TRUE(f.host.controlOut(setup(0x02, 1, 0, 0x81, 0)));
  EXPECT_FALSE(f.device.endpointHalted(0x81));
  EXPECT_EQ(f.host.controlIn(setup(0x82, 0, 0, 0x81, 2)), (Bytes{0, 0}));
  Bytes got = f.host.bulkIn(4096);
  Bytes expected = msg;
  expected.insert(expected.end(), msg.begin(), msg.begin() + 10);
  EXPECT_EQ(got, expected);
  // Halting and clearing the OUT endpoint re-arms it.
  ASSERT_TRUE(f.host.controlOut(setup(0x02, 3, 0, 0x01, 0)));
  EXPECT_FALSE(f.host.bulkOutPacket(Bytes{1, 2, 3}));
  ASSERT_TRUE(f.host.controlOut(setup(0x02, 1, 0, 0x01, 0)));
  EXPECT_TRUE(f.host.bulkOutPacket(Bytes{1, 2, 3}));
  // Only ENDPOINT_HALT is a feature of endpoints.
  EXPECT_FALSE(f.host.controlOut(setup(0x02, 3, 1, 0x81, 0)));
  // Device features: remote wakeup is not offered.
  EXPECT_FALSE(f.host.controlOut(setup(0x00, 3, 1, 0, 0)));
}

TEST(UsbDeviceTest, ClearHaltOnRunningEndpointKeepsStreaming) {
  // libusb_clear_halt() is also used to resynchronise data toggles on an endpoint that is not halted.
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  Bytes msg(70, 0xAB);
  ASSERT_TRUE(f.device.write(msg.data(), msg.size()).isOk());
  ASSERT_TRUE(f.host.controlOut(setup(0x02, 1, 0, 0x81, 0)));
  EXPECT_EQ(f.host.bulkIn(4096), msg);
}

TEST(UsbDeviceTest, StalledRequestsRecoverOnNextSetup) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  const std::uint32_t before = f.device.counters().control_stalls;
  EXPECT_FALSE(f.host.controlIn(setup(0x80, 6, 0x0600, 0, 10)));  // DEVICE_QUALIFIER: full speed only
  EXPECT_FALSE(f.host.controlIn(setup(0x80, 6, 0x0201, 0, 9)));   // configuration index 1
  EXPECT_FALSE(f.host.controlIn(setup(0x80, 6, 0x0700, 0, 9)));   // OTHER_SPEED_CONFIGURATION
  EXPECT_FALSE(f.host.controlIn(setup(0xC0, 0x42, 0, 0, 4)));     // vendor request
  EXPECT_FALSE(f.host.controlOut(setup(0x00, 7, 0x0100, 0, 18), Bytes(18, 0)));  // SET_DESCRIPTOR
  EXPECT_FALSE(f.host.controlOut(setup(0x00, 5, 3, 0, 0)));  // SET_ADDRESS while configured
  EXPECT_EQ(f.device.counters().control_stalls, before + 6);
  auto d = f.host.controlIn(setup(0x80, 6, 0x0100, 0, 18));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->size(), 18u);
}

TEST(UsbDeviceTest, StreamPacketisationAndZlpRules) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  auto run = [&](std::size_t size) {
    Bytes msg(size);
    for (std::size_t i = 0; i < size; ++i) msg[i] = static_cast<std::uint8_t>(i * 7 + size);
    EXPECT_TRUE(f.device.write(msg.data(), msg.size()).isOk());
    std::vector<std::size_t> packets;
    Bytes got;
    for (int i = 0; i < 10; ++i) {
      Bytes part = f.host.bulkIn(512, &packets);
      got.insert(got.end(), part.begin(), part.end());
    }
    EXPECT_EQ(got, msg);
    return packets;
  };
  EXPECT_EQ(run(100), (std::vector<std::size_t>{64, 36}));
  EXPECT_EQ(run(64), (std::vector<std::size_t>{64, 0}));  // full last packet → ZLP
  EXPECT_EQ(run(128), (std::vector<std::size_t>{64, 64, 0}));
  EXPECT_EQ(run(1), (std::vector<std::size_t>{1}));
  EXPECT_EQ(f.device.counters().stream_zlps, 2u);
  ASSERT_TRUE(f.device.write(nullptr, 0).isOk());
  EXPECT_FALSE(f.driver.eps[0x81].pending.has_value());
}

TEST(UsbDeviceTest, StreamQueueIsAllOrNothing) {
  Fixture f;
  Bytes big(kStreamBufferBytes + 1);
  EXPECT_EQ(f.device.write(big.data(), 10).code(), StatusCode::kUnavailable);  // not configured
  ASSERT_TRUE(f.host.enumerate());
  EXPECT_EQ(f.device.write(big.data(), big.size()).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(f.device.writeCapacity(), kStreamBufferBytes);
  Bytes chunk(1000, 0x5A);
  int accepted = 0;
  while (f.device.write(chunk.data(), chunk.size()).isOk()) ++accepted;
  EXPECT_EQ(accepted, 4);
  EXPECT_LT(f.device.writeSpace(), chunk.size());
  EXPECT_EQ(f.device.counters().stream_rejected, 3u);
  // Draining frees space.
  Bytes got;
  for (int i = 0; i < 100; ++i) {
    Bytes part = f.host.bulkIn(4096);
    got.insert(got.end(), part.begin(), part.end());
  }
  EXPECT_EQ(got.size(), 4000u);
  EXPECT_EQ(f.device.writeSpace(), kStreamBufferBytes);
}

TEST(UsbDeviceTest, CommandsArriveAsAByteStreamWithBackPressure) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  Bytes sent;
  int packets = 0;
  for (;; ++packets) {
    Bytes pkt(64);
    for (std::size_t i = 0; i < pkt.size(); ++i) pkt[i] = static_cast<std::uint8_t>(sent.size() + i);
    if (!f.host.bulkOutPacket(pkt)) break;
    sent.insert(sent.end(), pkt.begin(), pkt.end());
  }
  EXPECT_EQ(packets, static_cast<int>(kCommandBufferBytes / 64));  // then NAK
  std::uint8_t buf[100];
  Bytes got;
  std::size_t n = f.device.read(buf, sizeof(buf));
  EXPECT_EQ(n, 100u);
  got.insert(got.end(), buf, buf + n);
  EXPECT_TRUE(f.host.bulkOutPacket(Bytes{0xEE}));  // room for a packet again → re-armed
  sent.push_back(0xEE);
  while ((n = f.device.read(buf, sizeof(buf))) > 0) got.insert(got.end(), buf, buf + n);
  EXPECT_EQ(got, sent);
  EXPECT_EQ(f.device.counters().command_bytes, sent.size());
}

TEST(UsbDeviceTest, DfuRuntimeRequests) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  auto status = f.host.controlIn(setup(0xA1, 3, 0, 1, 6));
  ASSERT_TRUE(status);
  EXPECT_EQ(*status, (Bytes{0, 0, 0, 0, 0, 0}));  // OK, 0 ms, appIDLE
  auto state = f.host.controlIn(setup(0xA1, 5, 0, 1, 1));
  ASSERT_TRUE(state);
  EXPECT_EQ(*state, Bytes{0});
  EXPECT_FALSE(f.host.controlOut(setup(0x21, 1, 0, 1, 4), Bytes(4, 0)));  // DNLOAD: not in runtime mode
  EXPECT_FALSE(f.host.controlIn(setup(0xA1, 3, 0, 0, 6)));  // DFU request to the stream interface
  // DETACH: the hook runs only once the status stage is complete.
  f.device.onSetup(setup(0x21, 0, 500, 1, 0).data());
  EXPECT_EQ(f.detach.calls, 0);
  ASSERT_TRUE(f.driver.eps[0x80].pending.has_value());
  f.driver.eps[0x80].pending.reset();
  f.device.onInComplete(0x80);
  EXPECT_EQ(f.detach.calls, 1);
  EXPECT_EQ(f.detach.last_timeout_ms, 500);
  EXPECT_EQ(f.device.dfuState(), dfu::kStateAppDetach);
  state = f.host.controlIn(setup(0xA1, 5, 0, 1, 1));
  EXPECT_EQ(state, Bytes{1});
  EXPECT_EQ(f.device.counters().dfu_detaches, 1u);
}

TEST(UsbDeviceTest, DetachAbortedBySetupDoesNotFire) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  f.device.onSetup(setup(0x21, 0, 500, 1, 0).data());
  f.driver.eps[0x80].pending.reset();
  ASSERT_TRUE(f.host.controlIn(setup(0x80, 6, 0x0100, 0, 18)));  // the status stage never completed
  EXPECT_EQ(f.detach.calls, 0);
}

TEST(UsbDeviceTest, BusResetDeconfiguresAndFlushes) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  Bytes msg(300, 1);
  ASSERT_TRUE(f.device.write(msg.data(), msg.size()).isOk());
  f.device.onBusReset();
  EXPECT_FALSE(f.device.connected());
  EXPECT_EQ(f.device.address(), 0);
  EXPECT_EQ(f.device.state(), DeviceState::kDefault);
  EXPECT_EQ(f.device.writeSpace(), kStreamBufferBytes);
  ASSERT_TRUE(f.host.enumerate());
  Bytes fresh(5, 9);
  ASSERT_TRUE(f.device.write(fresh.data(), fresh.size()).isOk());
  EXPECT_EQ(f.host.bulkIn(4096), fresh);  // nothing of the old burst leaks into the new session
}

TEST(UsbDeviceTest, RandomMessagesSurviveRandomHostTransfers) {
  Fixture f;
  ASSERT_TRUE(f.host.enumerate());
  std::mt19937 rng(1234);
  Bytes sent, got;
  for (int round = 0; round < 3000; ++round) {
    const std::size_t size = std::uniform_int_distribution<std::size_t>(1, 450)(rng);
    Bytes msg(size);
    for (auto& b : msg) b = static_cast<std::uint8_t>(rng());
    if (f.device.write(msg.data(), msg.size()).isOk()) sent.insert(sent.end(), msg.begin(), msg.end());
    const std::size_t urb = 64 * std::uniform_int_distribution<std::size_t>(1, 16)(rng);
    if (rng() % 2 == 0) {
      Bytes part = f.host.bulkIn(urb);
      got.insert(got.end(), part.begin(), part.end());
    }
  }
  for (int i = 0; i < 1000; ++i) {
    Bytes part = f.host.bulkIn(4096);
    got.insert(got.end(), part.begin(), part.end());
  }
  EXPECT_EQ(got, sent);
  EXPECT_GT(sent.size(), 100000u);
}

// Fuzz: random setup packets, OUT data, IN completions and resets in any order. The stack must never
// hand the driver an oversized packet, a second packet on a busy endpoint or a packet on a closed
// endpoint (FakeDriver's EXPECTs), never read or write out of bounds (ASan), and must still
// enumerate afterwards.
TEST(UsbDeviceFuzzTest, RandomControlTrafficNeverBreaksTheStack) {
  std::mt19937 rng(20261213);
  for (int run = 0; run < 200; ++run) {
    Fixture f;
    for (int step = 0; step < 400; ++step) {
      const unsigned action = rng() % 16;
      if (action < 8) {
        std::uint8_t s[8];
        for (auto& b : s) b = static_cast<std::uint8_t>(rng());
        if (action < 5) {  // bias towards plausible requests
          static constexpr std::uint8_t kTypes[] = {0x00, 0x80, 0x01, 0x81, 0x02, 0x82, 0x21, 0xA1};
          s[0] = kTypes[rng() % 8];
          s[1] = static_cast<std::uint8_t>(rng() % 13);
          s[6] = static_cast<std::uint8_t>(rng() % 2 == 0 ? 0 : rng());
          s[7] = static_cast<std::uint8_t>(rng() % 4 == 0 ? rng() : 0);
        }
        f.device.onSetup(s);
      } else if (action < 11) {
        auto& in0 = f.driver.eps[0x80];
        if (in0.pending) {
          in0.pending.reset();
          f.device.onInComplete(0x80);
        }
        auto& in1 = f.driver.eps[0x81];
        if (in1.pending) {
          in1.pending.reset();
          f.device.onInComplete(0x81);
        }
      } else if (action < 13) {
        const std::uint8_t ep = rng() % 2 == 0 ? 0x00 : 0x01;
        auto& e = f.driver.eps[ep];
        if (e.armed) {
          Bytes data(rng() % (*e.armed + 1u));
          for (auto& b : data) b = static_cast<std::uint8_t>(rng());
          e.armed.reset();
          f.device.onOutPacket(ep, data.data(), static_cast<std::uint16_t>(data.size()));
        }
      } else if (action == 13) {
        Bytes msg(rng() % 300);
        (void)f.device.write(msg.data(), msg.size());
      } else if (action == 14) {
        std::uint8_t buf[64];
        (void)f.device.read(buf, sizeof(buf));
      } else if (rng() % 8 == 0) {
        f.device.onBusReset();
      }
      if (::testing::Test::HasFailure()) return;
    }
    for (auto& [addr, e] : f.driver.eps) e.pending.reset();
    ASSERT_TRUE(f.host.enumerate()) << "run " << run;
  }
}

}  // namespace
}  // namespace selftouch::fw::usb
