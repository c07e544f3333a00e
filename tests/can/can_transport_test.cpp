// The CAN transport's host-side paths: URI parsing, replay of a candump log through the decoder
// into a TransportSink, and the error for a missing interface. (Live SocketCAN needs a kernel with
// AF_CAN: see the kernel-labelled tests in this folder.)
#include "selftouch/transport/can_transport.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "selftouch/host/error.hpp"
#include "selftouch/wire/can_messages.hpp"

namespace selftouch::host {
namespace {

struct Sink : TransportSink {
  std::mutex m;
  std::condition_variable cv;
  std::vector<FeatureSample> features;
  std::vector<LinkState> states;
  std::string capture;
  void onFeatures(const FeatureSample& s) override {
    const std::lock_guard l(m);
    features.push_back(s);
  }
  void onLinkState(LinkState s) override {
    const std::lock_guard l(m);
    states.push_back(s);
    cv.notify_all();
  }
  void onCapture(std::span<const std::uint8_t> bytes, std::int64_t) override {
    const std::lock_guard l(m);
    capture.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  }
  bool waitEnded() {
    std::unique_lock l(m);
    return cv.wait_for(l, std::chrono::seconds(10),
                       [&] { return !states.empty() && states.back() == LinkState::kEnded; });
  }
};

SocketCanFrame toSocket(const wire::CanFrame& f) {
  SocketCanFrame s;
  s.id = f.id;
  s.len = f.dlc;
  for (std::size_t i = 0; i < 8; ++i) s.data[i] = f.data[i];
  return s;
}

TEST(CanUri, ParsesLiveAndReplayForms) {
  CanUri u = parseCanUri("can://vcan0");
  EXPECT_EQ(u.kind, CanUri::Kind::kLive);
  EXPECT_EQ(u.iface, "vcan0");
  EXPECT_EQ(u.node, 0);
  EXPECT_TRUE(u.filter);
  u = parseCanUri("can://can1/7?filter=0&fd=0&period_us=500");
  EXPECT_EQ(u.iface, "can1");
  EXPECT_EQ(u.node, 7);
  EXPECT_FALSE(u.filter);
  EXPECT_FALSE(u.fd);
  EXPECT_DOUBLE_EQ(u.period_us, 500.0);
  u = parseCanUri("candump:///tmp/x.log?node=3&iface=vcan0&realtime=1");
  EXPECT_EQ(u.kind, CanUri::Kind::kReplay);
  EXPECT_EQ(u.file, "/tmp/x.log");
  EXPECT_EQ(u.node, 3);
  EXPECT_EQ(u.iface, "vcan0");
  EXPECT_TRUE(u.realtime);
  for (const char* bad :
       {"can://", "can://vcan0/16", "can://vcan0/x", "can://vcan0?nope=1", "can://vcan0?filter=2",
        "candump://", "candump://f?filter=1", "usb://vcan0", "can://vcan0?period_us=1"}) {
    EXPECT_THROW((void)parseCanUri(bad), DeviceError) << bad;
  }
  try {
    (void)parseCanUri("can://vcan0/99");
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("can://vcan0/99"), std::string::npos) << e.what();
  }
}

TEST(CanTransport, RegisteredInTheTransportRegistry) {
  EXPECT_TRUE(TransportRegistry::instance().has("can"));
  EXPECT_TRUE(TransportRegistry::instance().has("candump"));
  auto t = TransportRegistry::instance().open("can://vcan0/2");
  EXPECT_EQ(t->uri(), "can://vcan0/2");
}

TEST(CanTransport, MissingInterfaceIsADeviceErrorNamingIt) {
  CanTransport t("can://selftouch-no-such-if0");
  Sink sink;
  try {
    t.start(sink);
    FAIL() << "start() should throw";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("selftouch-no-such-if0"), std::string::npos) << e.what();
  }
}

TEST(CanTransport, ReplaysACandumpLogThroughTheDecoder) {
  const std::string path = ::testing::TempDir() + "/selftouch_can_replay_test.log";
  {
    CandumpWriter w(path);
    std::int64_t t_us = 1'700'000'000'000'000;
    for (std::uint32_t seq = 0; seq < 1000; ++seq) {
      features::ContactFeatures f;
      f.pressure = 16u * seq;
      f.cop_x_um = 5 * static_cast<std::int32_t>(seq);
      f.flags = features::kFlagContact;
      f.region_count = 1;
      w.write({t_us, "vcan0", toSocket(wire::encodeCanFeatures(2, seq, f).value())});
      // Frames of another node and another interface must be ignored.
      w.write({t_us, "vcan0", toSocket(wire::encodeCanFeatures(5, seq, f).value())});
      w.write({t_us, "vcan1", toSocket(wire::encodeCanFeatures(2, seq + 7, f).value())});
      if (seq % 190 == 189) {
        w.write(
            {t_us, "vcan0",
             toSocket(wire::encodeCanTimeSync(2, {static_cast<std::uint32_t>(526u * seq), seq}).value())});
      }
      t_us += 526;
    }
    w.commit();
  }
  CanTransport t("candump://" + path + "?node=2&iface=vcan0");
  Sink sink;
  t.start(sink);
  ASSERT_TRUE(sink.waitEnded());
  t.stop();
  ASSERT_EQ(sink.features.size(), 1000u);
  for (std::uint32_t seq = 0; seq < 1000; ++seq) {
    const auto& s = sink.features[seq];
    EXPECT_EQ(s.header.sequence, seq);
    EXPECT_EQ(s.features.pressure, 16u * seq);
    EXPECT_EQ(s.features.cop_x_um, 5 * static_cast<std::int32_t>(seq));
    // Features before the first sync are held and timed by it; after the last one, extrapolated.
    EXPECT_EQ(s.header.device_time_us, 526u * seq) << seq;
  }
  const CanTransportCounters c = t.canCounters();
  EXPECT_EQ(c.stream.lost_features, 0u);
  EXPECT_EQ(c.stream.foreign, 1000u);  // node 5 (vcan1's records are filtered by interface)
  EXPECT_EQ(c.stream.untimed, 0u);
  // Every replayed record is also handed to onCapture as its candump line.
  EXPECT_EQ(std::count(sink.capture.begin(), sink.capture.end(), '\n'), 2005);
  EXPECT_EQ(sink.capture.substr(0, 30), "(1700000000.000000) vcan0 102#");
  std::remove(path.c_str());
}

TEST(CanTransport, ReplayOfAMissingFileThrowsFromStart) {
  CanTransport t("candump:///nonexistent/selftouch.log");
  Sink sink;
  EXPECT_THROW(t.start(sink), SystemError);
}

}  // namespace
}  // namespace selftouch::host
