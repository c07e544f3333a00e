#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "selftouch/host/error.hpp"
#include "selftouch/transport/transport.hpp"

namespace selftouch::host {
namespace {

class NullTransport final : public Transport {
 public:
  explicit NullTransport(std::string uri) : uri_(std::move(uri)) {}
  std::string uri() const override { return uri_; }
  void start(TransportSink&) override {}
  void stop() noexcept override {}
  CommandReply command(const Command&, std::chrono::milliseconds) override { return {}; }
  DeviceInfo deviceInfo(std::chrono::milliseconds) override { return {}; }
  TransportCounters counters() const override { return {}; }

 private:
  std::string uri_;
};

TEST(UriTest, SplitsSchemeAndBody) {
  EXPECT_EQ(uriScheme("usb://1209:0001/ABC"), "usb");
  EXPECT_EQ(uriBody("usb://1209:0001/ABC"), "1209:0001/ABC");
  EXPECT_EQ(uriScheme("nothing"), "");
  EXPECT_EQ(uriBody("replay:///tmp/x.strec"), "/tmp/x.strec");
}

TEST(UriTest, SplitsLocationAndOptionsInOrder) {
  const UriParts p = splitUri("can://vcan0/3?filter=0&period_us=526&");
  EXPECT_EQ(p.location, "vcan0/3");
  ASSERT_EQ(p.options.size(), 2u);
  EXPECT_EQ(p.options[0].key, "filter");
  EXPECT_EQ(p.options[0].value, "0");
  EXPECT_EQ(p.options[1].key, "period_us");
  EXPECT_EQ(p.options[1].value, "526");
  EXPECT_TRUE(splitUri("replay:///tmp/x.strec").options.empty());
  EXPECT_EQ(splitUri("sim://?seed=2").location, "");
  EXPECT_EQ(splitUri("sim://?seed=").options.at(0).value, "");
  try {
    (void)splitUri("sim://?seed=1&frames");
    FAIL() << "an option without '=' must be rejected";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("sim://?seed=1&frames"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'frames'"), std::string::npos) << e.what();
  }
}

TEST(PacingTest, SleepUntilReachesTheDeadlineOrStopsEarly) {
  std::atomic<bool> stop{false};
  const std::int64_t t0 = monotonicNowNs();
  EXPECT_TRUE(sleepUntilNs(t0 + 3'000'000, stop, 1'000'000));
  EXPECT_GE(monotonicNowNs(), t0 + 3'000'000);
  EXPECT_TRUE(sleepUntilNs(t0, stop, 1'000'000));  // already due
  // A stop request ends a far-off wait within about one slice.
  std::thread stopper([&stop] {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    stop = true;
  });
  const std::int64_t t1 = monotonicNowNs();
  EXPECT_FALSE(sleepUntilNs(t1 + 60'000'000'000, stop, 2'000'000));
  stopper.join();
  EXPECT_LT(monotonicNowNs() - t1, 30'000'000'000);  // far less than the 60 s deadline
}

TEST(TransportRegistryTest, OpensRegisteredSchemeAndNamesKnownOnesOtherwise) {
  auto& registry = TransportRegistry::instance();
  registry.add("nulltest", "//anything (test)",
               [](const std::string& uri) { return std::make_unique<NullTransport>(uri); });
  EXPECT_TRUE(registry.has("nulltest"));
  auto t = registry.open("nulltest://x");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->uri(), "nulltest://x");
  try {
    (void)registry.open("bogus://x");
    FAIL() << "expected DeviceError";
  } catch (const DeviceError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bogus"), std::string::npos) << what;
    EXPECT_NE(what.find("nulltest://"), std::string::npos) << what;
  }
}

TEST(SequenceTrackerTest, CountsGapsAcrossWrap) {
  SequenceTracker t(16);
  EXPECT_EQ(t.update(65534), 0u);
  EXPECT_EQ(t.update(65535), 0u);
  EXPECT_EQ(t.update(0), 0u);
  EXPECT_EQ(t.update(3), 2u);
  bool dup = false;
  EXPECT_EQ(t.update(3, &dup), 0u);
  EXPECT_TRUE(dup);
  EXPECT_EQ(t.update(1, &dup), 0u);
  EXPECT_TRUE(dup);
  EXPECT_EQ(t.update(4, &dup), 0u);
  EXPECT_FALSE(dup);
  t.reset();
  EXPECT_EQ(t.update(1000), 0u);
}

TEST(SequenceTrackerTest, ThirtyTwoBitSequence) {
  SequenceTracker t(32);
  EXPECT_EQ(t.update(0xFFFFFFFFu), 0u);
  EXPECT_EQ(t.update(1), 1u);
}

}  // namespace
}  // namespace selftouch::host
