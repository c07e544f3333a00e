#include "selftouch/fwsim/replay.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace selftouch::fwsim {
namespace {

std::string tempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("selftouch_replay_" + name + "_" + std::to_string(::getpid())))
      .string();
}

TEST(Replay, RoundTripsFramesAndTimestamps) {
  const std::string path = tempPath("rt");
  {
    ReplayWriter w(path, 526);
    for (int n = 0; n < 3; ++n) {
      geometry::TaxelFrame f;
      for (int i = 0; i < 256; ++i)
        f[static_cast<std::size_t>(i)] = static_cast<std::uint16_t>((i * 16 + n) % 4096);
      w.write(f, 1000u + static_cast<std::uint64_t>(n) * 526u);
    }
    EXPECT_FALSE(std::filesystem::exists(path));  // only after close()
    w.close();
  }
  EXPECT_EQ(std::filesystem::file_size(path), kReplayHeaderBytes + 3 * kReplayRecordBytes);
  ReplayReader r(path);
  EXPECT_EQ(r.framePeriodUs(), 526u);
  geometry::TaxelFrame f;
  std::uint64_t ts = 0;
  for (int n = 0; n < 3; ++n) {
    ASSERT_TRUE(r.next(f, ts));
    EXPECT_EQ(ts, 1000u + static_cast<std::uint64_t>(n) * 526u);
    EXPECT_EQ(f[17], (17 * 16 + n) % 4096);
  }
  EXPECT_FALSE(r.next(f, ts));
  r.rewind();
  EXPECT_TRUE(r.next(f, ts));
  std::filesystem::remove(path);
}

TEST(Replay, ErrorsNameTheFileAndTheOffset) {
  const std::string path = tempPath("bad");
  {
    ReplayWriter w(path, 526);
    geometry::TaxelFrame f{};
    w.write(f, 1);
    w.write(f, 2);
    w.close();
  }
  // Truncate the second record.
  std::filesystem::resize_file(path, kReplayHeaderBytes + kReplayRecordBytes + 100);
  ReplayReader r(path);
  geometry::TaxelFrame f;
  std::uint64_t ts;
  ASSERT_TRUE(r.next(f, ts));
  try {
    (void)r.next(f, ts);
    FAIL() << "truncated record accepted";
  } catch (const ReplayError& e) {
    EXPECT_EQ(e.offset(), kReplayHeaderBytes + kReplayRecordBytes);
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << "NOPE0123456789ab";
  }
  EXPECT_THROW(ReplayReader{path}, ReplayError);
  // A value above 12 bits.
  {
    ReplayWriter w(path, 526);
    geometry::TaxelFrame g{};
    g[3] = 5000;
    w.write(g, 1);
    w.close();
  }
  ReplayReader r2(path);
  try {
    (void)r2.next(f, ts);
    FAIL() << "13-bit value accepted";
  } catch (const ReplayError& e) {
    EXPECT_EQ(e.offset(), kReplayHeaderBytes + 8 + 6);
  }
  std::filesystem::remove(path);
  EXPECT_THROW(ReplayReader{path}, ReplayError);
}

}  // namespace
}  // namespace selftouch::fwsim
