#include <gtest/gtest.h>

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
