// candump -L log format: golden lines as can-utils prints them, round trips, malformed input.
#include "selftouch/transport/can_log.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include "selftouch/host/error.hpp"

namespace selftouch::host {
namespace {

SocketCanFrame classic(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  SocketCanFrame f;
  f.id = id;
  for (auto b : bytes) f.data[f.len++] = b;
  return f;
}

// Lines below are verbatim output of can-utils 2020.11 `candump -L` (captured in the kernel smoke
// test guest) and of the formats its lib.c documents.
TEST(CandumpLog, ParsesGoldenLinesFromCandump) {
  CandumpRecord r;
  ASSERT_TRUE(parseCandumpLine("(1797122200.611852) vcan0 123#DEADBEEF", r));
  EXPECT_EQ(r.time_us, 1797122200611852);
  EXPECT_EQ(r.iface, "vcan0");
  EXPECT_EQ(r.frame, classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF}));

  ASSERT_TRUE(parseCandumpLine("(1797122294.482653) vcan0 1F334455#0011223344556677\n", r));
  EXPECT_TRUE(r.frame.extended);
  EXPECT_EQ(r.frame.id, 0x1F334455u);
  EXPECT_EQ(r.frame.len, 8);
  EXPECT_EQ(r.frame.data[7], 0x77);

  ASSERT_TRUE(parseCandumpLine("(1797122294.510438) vcan0 321##5000102030405060708090A0B0C0D0E0F", r));
  EXPECT_TRUE(r.frame.fd);
  EXPECT_EQ(r.frame.fd_flags, 5);
  EXPECT_EQ(r.frame.len, 16);
  EXPECT_EQ(r.frame.data[15], 0x0F);

  ASSERT_TRUE(parseCandumpLine("(0000000001.000001) can0 20000080#0000000000000000", r));
  EXPECT_TRUE(r.frame.error);
  EXPECT_EQ(r.frame.id, 0x80u);  // CAN_ERR_BUSERROR
  EXPECT_EQ(r.time_us, 1000001);

  ASSERT_TRUE(parseCandumpLine("(0000000001.000001) can0 123#R", r));
  EXPECT_TRUE(r.frame.remote);
  EXPECT_EQ(r.frame.len, 0);
  ASSERT_TRUE(parseCandumpLine("(0000000001.000001) can0 123#R4", r));
  EXPECT_EQ(r.frame.len, 4);
  ASSERT_TRUE(parseCandumpLine("(0000000001.000001) can0 123#", r));
  EXPECT_EQ(r.frame.len, 0);
  ASSERT_TRUE(parseCandumpLine("(0000000001.000001) can0 123#11.22.33", r));  // cansend separators
  EXPECT_EQ(r.frame, classic(0x123, {0x11, 0x22, 0x33}));
  ASSERT_TRUE(parseCandumpLine("(0000000001.000001) can0 123#1122334455667788_C", r));
  EXPECT_EQ(r.frame.len8_dlc, 12);
  ASSERT_TRUE(parseCandumpLine("(1.5) can0 123#00 R", r));  // newer candump's direction marker
  EXPECT_EQ(r.time_us, 1500000);
}

TEST(CandumpLog, FormatsExactlyLikeCandump) {
  CandumpRecord r{1797122200611852, "vcan0", classic(0x123, {0xDE, 0xAD, 0xBE, 0xEF})};
  EXPECT_EQ(formatCandumpLine(r), "(1797122200.611852) vcan0 123#DEADBEEF");
  r.time_us = 42;
  r.frame = classic(0x7FF, {});
  EXPECT_EQ(formatCandumpLine(r), "(0000000000.000042) vcan0 7FF#");
  SocketCanFrame ext = classic(0x1F334455, {0x00, 0x11});
  ext.extended = true;
  EXPECT_EQ(formatCanFrame(ext), "1F334455#0011");
  SocketCanFrame small_ext = classic(0x5, {});
  small_ext.extended = true;
  EXPECT_EQ(formatCanFrame(small_ext), "00000005#");
  SocketCanFrame fd = classic(0x321, {0x00, 0x01});
  fd.fd = true;
  fd.fd_flags = 5;
  EXPECT_EQ(formatCanFrame(fd), "321##50001");
  SocketCanFrame err = classic(0x40, {0, 0, 0, 0, 0, 0, 0, 0});
  err.error = true;
  EXPECT_EQ(formatCanFrame(err), "20000040#0000000000000000");
  SocketCanFrame rtr;
  rtr.id = 0x120;
  rtr.remote = true;
  rtr.len = 8;
  EXPECT_EQ(formatCanFrame(rtr), "120#R8");
}

TEST(CandumpLog, RejectsMalformedLinesWithAReason) {
  CandumpRecord r;
  std::string error;
  for (const char* bad :
       {"vcan0 123#00", "(12) vcan0 123#00", "(1.0)vcan0 123#00", "(1.0) vcan0", "(1.0) vcan0 12#00",
        "(1.0) vcan0 1234#00", "(1.0) vcan0 800#00", "(1.0) vcan0 123#0", "(1.0) vcan0 123#GG",
        "(1.0) vcan0 123#001122334455667788", "(1.0) vcan0 123##",
        "(1.0) vcan0 123##1"
        "000102030405060708",
        "(1.0) vcan0 123#R9", "(1.0) vcan0 123#00_C", "(1.0) vcan0 4FFFFFFF#00", "(1.0 vcan0 123#00",
        "(.5) vcan0 123#00"}) {
    EXPECT_FALSE(parseCandumpLine(bad, r, &error)) << bad;
    EXPECT_FALSE(error.empty()) << bad;
  }
  EXPECT_FALSE(parseCandumpLine("", r, &error));
  EXPECT_TRUE(error.empty());
  EXPECT_FALSE(parseCandumpLine("# comment", r, &error));
  EXPECT_TRUE(error.empty());
}

TEST(CandumpLog, RandomFramesRoundTrip) {
  std::mt19937 rng(7);  // deterministic
  const std::uint8_t fd_lengths[] = {0, 1, 5, 8, 12, 16, 20, 24, 32, 48, 64};
  for (int i = 0; i < 5000; ++i) {
    CandumpRecord r;
    r.time_us = static_cast<std::int64_t>(rng() % 4'000'000'000u) * 1'000'000 +
                static_cast<std::int64_t>(rng() % 1'000'000);
    r.iface = i % 2 == 0 ? "vcan0" : "can1";
    SocketCanFrame& f = r.frame;
    const auto kind = static_cast<unsigned>(rng() % 5);
    f.extended = kind == 1 || (kind == 3 && rng() % 2 == 0);
    f.id = f.extended ? rng() & 0x1FFFFFFFu : rng() & 0x7FFu;
    if (kind == 2) {
      f.remote = true;
      f.len = static_cast<std::uint8_t>(rng() % 9);
    } else if (kind == 3) {
      f.fd = true;
      f.fd_flags = static_cast<std::uint8_t>(rng() % 8);
      f.len = fd_lengths[rng() % std::size(fd_lengths)];
    } else if (kind == 4) {
      f.error = true;
      f.extended = false;
      f.id = rng() & 0x3FFu;
      f.len = 8;
    } else {
      f.len = static_cast<std::uint8_t>(rng() % 9);
    }
    if (!f.remote) {
      for (int b = 0; b < f.len; ++b) f.data[static_cast<std::size_t>(b)] = static_cast<std::uint8_t>(rng());
    }
    CandumpRecord back;
    const std::string line = formatCandumpLine(r);
    std::string error;
    ASSERT_TRUE(parseCandumpLine(line, back, &error)) << line << ": " << error;
    EXPECT_EQ(back, r) << line;
  }
}

TEST(CandumpLog, GarbageNeverCrashes) {
  std::mt19937 rng(11);
  const std::string alphabet = "()#.R_ 0123456789ABCDEFabcdefxyz\t\r";
  CandumpRecord r;
  int parsed = 0;
  for (int i = 0; i < 20000; ++i) {
    std::string line = "(1.000000) vcan0 ";
    const std::size_t n = rng() % 40;
    for (std::size_t k = 0; k < n; ++k) line.push_back(alphabet[rng() % alphabet.size()]);
    if (rng() % 4 == 0) line.erase(0, rng() % line.size());
    std::string error;
    if (parseCandumpLine(line, r, &error)) {
      ++parsed;
      // Whatever parses must format back into something that parses to the same frame.
      CandumpRecord again;
      ASSERT_TRUE(parseCandumpLine(formatCandumpLine(r), again)) << line;
      EXPECT_EQ(again, r) << line;
    }
  }
  EXPECT_GT(parsed, 0);
}

TEST(CandumpLog, WriterIsAtomicAndReaderSkipsBadLines) {
  const std::string path = ::testing::TempDir() + "/selftouch_can_log_test.log";
  std::remove(path.c_str());
  {
    CandumpWriter writer(path);
    writer.write({1, "vcan0", classic(0x100, {1, 2, 3, 4, 5, 6, 7, 8})});
    // not committed: the file must not appear
  }
  EXPECT_FALSE(std::ifstream(path).good());
  {
    CandumpWriter writer(path);
    writer.write({1, "vcan0", classic(0x100, {1, 2, 3, 4, 5, 6, 7, 8})});
    writer.write({2, "vcan0", classic(0x110, {9})});
    writer.commit();
    EXPECT_EQ(writer.records(), 2u);
  }
  {
    std::ofstream append(path, std::ios::app);
    append << "\n# a comment\n(3.000000) vcan0 1xx#00\n(4.000000) vcan0 140#AA\n(5.0000";  // cut off
  }
  CandumpReader reader(path);
  std::vector<CandumpRecord> records;
  while (auto r = reader.next()) records.push_back(*r);
  ASSERT_EQ(records.size(), 3u);
  EXPECT_EQ(records[0].frame.id, 0x100u);
  EXPECT_EQ(records[1].time_us, 2);
  EXPECT_EQ(records[2].frame, classic(0x140, {0xAA}));
  EXPECT_EQ(reader.badLines(), 2u);
  EXPECT_NE(reader.lastError().find(":7:"), std::string::npos) << reader.lastError();
  std::remove(path.c_str());
  EXPECT_THROW(CandumpReader("/nonexistent/dir/x.log"), SystemError);
}

}  // namespace
}  // namespace selftouch::host

namespace selftouch::host {
namespace {

// Independent reference: the frame as a '0'/'1' string, CRC by long division, stuffing by scanning.
std::uint32_t referenceBits(const SocketCanFrame& f) {
  std::string s = "0";
  auto add = [&](std::uint32_t v, int count) {
    for (int i = count - 1; i >= 0; --i) s += ((v >> i) & 1u) ? '1' : '0';
  };
  add(f.id, 11);
  add(f.remote ? 1 : 0, 1);
  add(0, 2);
  add(f.len, 4);
  if (!f.remote) {
    for (int i = 0; i < f.len; ++i) add(f.data[static_cast<std::size_t>(i)], 8);
  }
  std::string rem = s + std::string(15, '0');  // polynomial division by x^15 + 0x4599
  const std::string poly = "1100010110011001";
  for (std::size_t i = 0; i + 15 < rem.size(); ++i) {
    if (rem[i] == '1') {
      for (std::size_t k = 0; k < poly.size(); ++k) rem[i + k] = rem[i + k] == poly[k] ? '0' : '1';
    }
  }
  s += rem.substr(rem.size() - 15);
  std::string out;
  int run = 0;
  char last = 'x';
  for (char c : s) {
    out += c;
    run = c == last ? run + 1 : 1;
    last = c;
    if (run == 5) {
      last = c == '0' ? '1' : '0';
      out += last;
      run = 1;
    }
  }
  return static_cast<std::uint32_t>(out.size()) + 13;
}

TEST(CanFrameBits, MatchesAReferenceAndTheTheoreticalBounds) {
  std::mt19937 rng(3);
  std::uint32_t lo = 1000, hi = 0;
  for (int i = 0; i < 4000; ++i) {
    SocketCanFrame f;
    f.id = static_cast<std::uint32_t>(rng() & 0x7FFu);
    f.len = 8;
    for (auto& b : f.data) b = static_cast<std::uint8_t>(i % 3 == 0 ? 0 : rng());
    if (i % 7 == 0) f.remote = true;
    const std::uint32_t bits = canFrameBits(f);
    ASSERT_EQ(bits, referenceBits(f)) << formatCanFrame(f);
    if (!f.remote) {
      lo = std::min(lo, bits);
      hi = std::max(hi, bits);
    }
  }
  EXPECT_GE(lo, 111u);  // 8 data bytes, no stuff bit
  EXPECT_LE(hi, 135u);  // the worst case
  SocketCanFrame zeros;
  zeros.len = 8;  // id 0, all-zero data: close to the worst case
  EXPECT_GT(canFrameBits(zeros), 125u);
  SocketCanFrame fd;
  fd.fd = true;
  EXPECT_EQ(canFrameBits(fd), 0u);
}

}  // namespace
}  // namespace selftouch::host
