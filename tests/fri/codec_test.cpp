// Golden-byte tests of the FRI 1.x codec. The offsets below are typed in from the fact sheet's
// tables (fri-lwr4.md §2.1–2.7), independently of the codec's own constants: every field gets a
// distinct value and the bytes at the table's offset are checked.
#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cstring>
#include <random>
#include <span>
#include <vector>

#include "selftouch/fri/protocol.hpp"

namespace selftouch::fri {
namespace {

std::uint16_t u16At(const std::uint8_t* b, std::size_t off) {
  return static_cast<std::uint16_t>(b[off] | (b[off + 1] << 8));
}
std::uint32_t u32At(const std::uint8_t* b, std::size_t off) {
  return static_cast<std::uint32_t>(b[off]) | (static_cast<std::uint32_t>(b[off + 1]) << 8) |
         (static_cast<std::uint32_t>(b[off + 2]) << 16) | (static_cast<std::uint32_t>(b[off + 3]) << 24);
}
float f32At(const std::uint8_t* b, std::size_t off) { return std::bit_cast<float>(u32At(b, off)); }

// Distinct value for field number `field`, element `i`.
float val(int field, int i) { return static_cast<float>(field) * 100.0F + static_cast<float>(i) + 0.25F; }

template <std::size_t N>
void fill(std::array<float, N>& a, int field) {
  for (std::size_t i = 0; i < N; ++i) a[i] = val(field, static_cast<int>(i));
}

struct FloatField {
  const char* name;
  std::size_t offset;
  int count;
  int field;
};

// Checks every float of every field against the pattern val(field, i) at the field's byte offset;
// returns where the last field ends.
std::size_t expectFloatFields(const std::uint8_t* p, std::span<const FloatField> fields) {
  std::size_t end = 0;
  for (const FloatField& f : fields) {
    for (int i = 0; i < f.count; ++i) {
      EXPECT_EQ(f32At(p, f.offset + 4 * static_cast<std::size_t>(i)), val(f.field, i))
          << f.name << "[" << i << "]";
    }
    end = f.offset + 4 * static_cast<std::size_t>(f.count);
  }
  return end;
}

MsrPacket patternMsr() {
  MsrPacket m;
  m.head = {0x1234, 0xBEEF, 916, 0x2006};
  fill(m.krl.real_data, 1);
  for (int i = 0; i < kUserSize; ++i) m.krl.int_data[static_cast<std::size_t>(i)] = -1000 - i;
  m.krl.bool_data = 0xA5C3;
  m.krl.fill = 0x0F0F;
  m.intf.timestamp_s = 12345.5F;
  m.intf.state = FriState::kCommand;
  m.intf.quality = FriQuality::kInvalid;  // −1 → 0xFFFF on the wire
  m.intf.desired_msr_sample_time_s = 0.001F;
  m.intf.desired_cmd_sample_time_s = 0.002F;
  m.intf.safety_limits = 0.75F;
  m.intf.stat = {0.99F, 0.00025F, 0.00005F, 0.01F, 0xDEADBEEF};
  m.robot.power = 0x007F;
  m.robot.control = FriControl::kJointImpedance;
  m.robot.error = 0x1111;
  m.robot.warning = 0x2222;
  fill(m.robot.temperature, 2);
  fill(m.data.msr_jnt_pos, 3);
  fill(m.data.msr_cart_pos, 4);
  fill(m.data.cmd_jnt_pos, 5);
  fill(m.data.cmd_jnt_pos_fri_offset, 6);
  fill(m.data.cmd_cart_pos, 7);
  fill(m.data.cmd_cart_pos_fri_offset, 8);
  fill(m.data.msr_jnt_trq, 9);
  fill(m.data.est_ext_jnt_trq, 10);
  fill(m.data.est_ext_tcp_ft, 11);
  fill(m.data.jacobian, 12);
  fill(m.data.mass_matrix, 13);
  fill(m.data.gravity, 14);
  return m;
}

CmdPacket patternCmd() {
  CmdPacket c;
  c.head = {0xFFFF, 0x0001, 376, 0x1005};
  fill(c.krl.real_data, 1);
  for (int i = 0; i < kUserSize; ++i) c.krl.int_data[static_cast<std::size_t>(i)] = 70000 + i;
  c.krl.bool_data = 0x8001;
  c.krl.fill = 0;
  c.cmd.cmd_flags = cmd_flags::kJointImpedanceControl | 0x80000000U;
  fill(c.cmd.jnt_pos, 20);
  fill(c.cmd.cart_pos, 21);
  fill(c.cmd.add_jnt_trq, 22);
  fill(c.cmd.add_tcp_ft, 23);
  fill(c.cmd.jnt_stiffness, 24);
  fill(c.cmd.jnt_damping, 25);
  fill(c.cmd.cart_stiffness, 26);
  fill(c.cmd.cart_damping, 27);
  return c;
}

TEST(FriCodec, MsrEveryFieldAtTheTableOffset) {
  std::array<std::uint8_t, 916> b{};
  encodeMsr(patternMsr(), b);
  const std::uint8_t* p = b.data();
  // §2.1 header.
  EXPECT_EQ(u16At(p, 0), 0x1234);
  EXPECT_EQ(u16At(p, 2), 0xBEEF);
  EXPECT_EQ(u16At(p, 4), 916);
  EXPECT_EQ(u16At(p, 6), 0x2006);
  // Little endian, byte by byte, for the header.
  EXPECT_EQ(b[0], 0x34);
  EXPECT_EQ(b[1], 0x12);
  EXPECT_EQ(b[6], 0x06);
  EXPECT_EQ(b[7], 0x20);
  // §2.2 KRL data.
  for (int i = 0; i < 16; ++i) EXPECT_EQ(f32At(p, 8 + 4 * static_cast<std::size_t>(i)), val(1, i));
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(static_cast<std::int32_t>(u32At(p, 72 + 4 * static_cast<std::size_t>(i))), -1000 - i);
  }
  EXPECT_EQ(u16At(p, 136), 0xA5C3);
  EXPECT_EQ(u16At(p, 138), 0x0F0F);
  // §2.3 interface state + statistics.
  EXPECT_EQ(f32At(p, 140), 12345.5F);
  EXPECT_EQ(u16At(p, 144), 2);
  EXPECT_EQ(u16At(p, 146), 0xFFFF);
  EXPECT_EQ(f32At(p, 148), 0.001F);
  EXPECT_EQ(f32At(p, 152), 0.002F);
  EXPECT_EQ(f32At(p, 156), 0.75F);
  EXPECT_EQ(f32At(p, 160), 0.99F);
  EXPECT_EQ(f32At(p, 164), 0.00025F);
  EXPECT_EQ(f32At(p, 168), 0.00005F);
  EXPECT_EQ(f32At(p, 172), 0.01F);
  EXPECT_EQ(u32At(p, 176), 0xDEADBEEFU);
  // §2.4 robot state.
  EXPECT_EQ(u16At(p, 180), 0x007F);
  EXPECT_EQ(u16At(p, 182), 3);
  EXPECT_EQ(u16At(p, 184), 0x1111);
  EXPECT_EQ(u16At(p, 186), 0x2222);
  // §2.4–2.5 float arrays: (name, absolute offset, count, pattern field).
  const FloatField fields[] = {
      {"temperature", 188, 7, 2},
      {"msrJntPos", 216, 7, 3},
      {"msrCartPos", 244, 12, 4},
      {"cmdJntPos", 292, 7, 5},
      {"cmdJntPosFriOffset", 320, 7, 6},
      {"cmdCartPos", 348, 12, 7},
      {"cmdCartPosFriOffset", 396, 12, 8},
      {"msrJntTrq", 444, 7, 9},
      {"estExtJntTrq", 472, 7, 10},
      {"estExtTcpFT", 500, 6, 11},
      {"jacobian", 524, 42, 12},
      {"massMatrix", 692, 49, 13},
      {"gravity", 888, 7, 14},
  };
  EXPECT_EQ(expectFloatFields(p, fields), 916U);
}

TEST(FriCodec, CmdEveryFieldAtTheTableOffset) {
  std::array<std::uint8_t, 376> b{};
  encodeCmd(patternCmd(), b);
  const std::uint8_t* p = b.data();
  EXPECT_EQ(u16At(p, 0), 0xFFFF);
  EXPECT_EQ(u16At(p, 2), 0x0001);
  EXPECT_EQ(u16At(p, 4), 376);
  EXPECT_EQ(u16At(p, 6), 0x1005);
  for (int i = 0; i < 16; ++i) EXPECT_EQ(f32At(p, 8 + 4 * static_cast<std::size_t>(i)), val(1, i));
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(static_cast<std::int32_t>(u32At(p, 72 + 4 * static_cast<std::size_t>(i))), 70000 + i);
  }
  EXPECT_EQ(u16At(p, 136), 0x8001);
  EXPECT_EQ(u32At(p, 140), 0x80000035U);  // JNTPOS|JNTTRQ|JNTSTIFF|JNTDAMP = 0x35
  const FloatField fields[] = {
      {"jntPos", 144, 7, 20},        {"cartPos", 172, 12, 21},     {"addJntTrq", 220, 7, 22},
      {"addTcpFT", 248, 6, 23},      {"jntStiffness", 272, 7, 24}, {"jntDamping", 300, 7, 25},
      {"cartStiffness", 328, 6, 26}, {"cartDamping", 352, 6, 27},
  };
  EXPECT_EQ(expectFloatFields(p, fields), 376U);
}

TEST(FriCodec, GoldenBytesOfAMinimalCommand) {
  // A hand-assembled CMD: seq 1, refl 0xFFFF, JNTPOS with jntPos[0] = π (0x40490FDB, the header's
  // byte-order check value), everything else zero.
  CmdPacket c;
  c.head = {1, 0xFFFF, 376, 0x1005};
  c.cmd.cmd_flags = cmd_flags::kJntPos;
  c.cmd.jnt_pos[0] = std::bit_cast<float>(0x40490FDBU);
  std::array<std::uint8_t, 376> b{};
  encodeCmd(c, b);
  const std::array<std::uint8_t, 12> head = {0x01, 0x00, 0xFF, 0xFF, 0x78, 0x01, 0x05, 0x10, 0, 0, 0, 0};
  EXPECT_TRUE(std::equal(head.begin(), head.end(), b.begin()));
  const std::array<std::uint8_t, 8> flags_pos = {0x01, 0x00, 0x00, 0x00, 0xDB, 0x0F, 0x49, 0x40};
  EXPECT_TRUE(std::equal(flags_pos.begin(), flags_pos.end(), b.begin() + 140));
  int nonzero = 0;
  for (const auto x : b) nonzero += x != 0 ? 1 : 0;
  EXPECT_EQ(nonzero, 1 + 2 + 2 + 2 + 1 + 4);  // seq, refl, size (0x0178), id, flags, π
}

TEST(FriCodec, RoundTrips) {
  const MsrPacket m = patternMsr();
  std::array<std::uint8_t, kMsrSize> b{};
  encodeMsr(m, b);
  MsrPacket d;
  ASSERT_TRUE(decodeMsr(b, d).isOk());
  std::array<std::uint8_t, kMsrSize> b2{};
  encodeMsr(d, b2);
  EXPECT_EQ(b, b2);
  EXPECT_EQ(d.intf.quality, FriQuality::kInvalid);
  EXPECT_EQ(d.intf.state, FriState::kCommand);
  EXPECT_EQ(d.data.jacobian[41], val(12, 41));
  const CmdPacket c = patternCmd();
  std::array<std::uint8_t, kCmdSize> cb{};
  encodeCmd(c, cb);
  CmdPacket cd;
  ASSERT_TRUE(decodeCmd(cb, cd).isOk());
  std::array<std::uint8_t, kCmdSize> cb2{};
  encodeCmd(cd, cb2);
  EXPECT_EQ(cb, cb2);
}

TEST(FriCodec, RejectsWrongLengthIdAndSizeWithoutTouchingTheOutput) {
  std::array<std::uint8_t, kMsrSize> b{};
  encodeMsr(patternMsr(), b);
  MsrPacket out;
  out.head.send_seq_count = 77;
  EXPECT_EQ(decodeMsr(std::span<const std::uint8_t>(b.data(), 915), out).code(), StatusCode::kDataLoss);
  std::vector<std::uint8_t> longer(b.begin(), b.end());
  longer.push_back(0);
  EXPECT_EQ(decodeMsr(longer, out).code(), StatusCode::kDataLoss);
  auto wrong_id = b;
  wrong_id[6] = 0x05;
  wrong_id[7] = 0x10;  // a CMD id in an MSR
  EXPECT_EQ(decodeMsr(wrong_id, out).code(), StatusCode::kUnimplemented);
  auto wrong_size = b;
  wrong_size[4] = 0x00;
  EXPECT_EQ(decodeMsr(wrong_size, out).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(out.head.send_seq_count, 77);
  CmdPacket c;
  EXPECT_EQ(decodeCmd(b, c).code(), StatusCode::kDataLoss);
}

TEST(FriCodec, FuzzedDatagramsNeverCrash) {
  std::mt19937 rng(99);
  std::uniform_int_distribution<int> byte(0, 255);
  std::array<std::uint8_t, kMsrSize> valid{};
  encodeMsr(patternMsr(), valid);
  int accepted = 0;
  for (int k = 0; k < 3000; ++k) {
    std::vector<std::uint8_t> d;
    if (k % 3 == 0) {
      d.resize(static_cast<std::size_t>(std::uniform_int_distribution<int>(0, 1200)(rng)));
      for (auto& x : d) x = static_cast<std::uint8_t>(byte(rng));
    } else {
      d.assign(valid.begin(), valid.end());
      for (int flips = 0; flips < 8; ++flips) {
        d[static_cast<std::size_t>(std::uniform_int_distribution<int>(0, kMsrSize - 1)(rng))] =
            static_cast<std::uint8_t>(byte(rng));
      }
    }
    MsrPacket m;
    CmdPacket c;
    if (decodeMsr(d, m).isOk()) {
      ++accepted;
      // Re-encoding reproduces the datagram exactly (no field is lost or normalised, NaNs included).
      std::array<std::uint8_t, kMsrSize> re{};
      encodeMsr(m, re);
      EXPECT_TRUE(std::equal(re.begin(), re.end(), d.begin()));
    }
    (void)decodeCmd(d, c).isOk();
  }
  EXPECT_GT(accepted, 100);
}

TEST(FriCodec, SequenceDeltaWraps) {
  EXPECT_EQ(seqDelta(0, 65535), 1);
  EXPECT_EQ(seqDelta(65535, 0), -1);
  EXPECT_EQ(seqDelta(5, 3), 2);
  EXPECT_EQ(seqDelta(3, 5), -2);
  EXPECT_EQ(seqDelta(10, 65530), 16);
}

}  // namespace
}  // namespace selftouch::fri
