// The USB/IP device model against a scripted "vhci_hcd": golden header bytes, enumeration,
// streaming through bulk IN URBs, commands through bulk OUT, halts and unlinks.
#include "selftouch/fwsim/usbip_model.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <optional>
#include <set>

namespace selftouch::fwsim {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes be32(std::uint32_t v) {
  return {static_cast<std::uint8_t>(v >> 24), static_cast<std::uint8_t>(v >> 16),
          static_cast<std::uint8_t>(v >> 8), static_cast<std::uint8_t>(v)};
}

struct Ret {
  UsbipHeader header;
  Bytes data;
};

class Kernel {
 public:
  Kernel() : device(model, fw::usb::UsbDeviceConfig{}) {
    model.setDevice(&device);
    model.attach(2);
  }

  Bytes submitBytes(std::uint32_t seq, std::uint32_t dir, std::uint32_t ep, std::int32_t length,
                    const Bytes& setup, const Bytes& out = {}) {
    UsbipHeader h;
    h.command = kUsbipCmdSubmit;
    h.seqnum = seq;
    h.devid = 0x00010002;
    h.direction = dir;
    h.ep = ep;
    h.word[0] = dir == kUsbipDirIn ? 0x200 : 0;
    h.word[1] = static_cast<std::uint32_t>(length);
    std::copy(setup.begin(), setup.end(), h.setup);
    Bytes b(kUsbipHeaderBytes);
    h.encode(b.data());
    b.insert(b.end(), out.begin(), out.end());
    return b;
  }

  void send(const Bytes& b) { ASSERT_TRUE(model.receive(b)); }

  /// Parses all complete RET_* messages from the model's output.
  std::vector<Ret> rets() {
    std::vector<Ret> out;
    auto& o = model.output();
    std::size_t pos = 0;
    while (o.size() - pos >= kUsbipHeaderBytes) {
      Ret r;
      r.header = UsbipHeader::decode(o.data() + pos);
      pos += kUsbipHeaderBytes;
      if (r.header.command == kUsbipRetSubmit && in_seqs.count(r.header.seqnum) != 0) {
        const std::size_t n = r.header.word[1];
        r.data.assign(o.begin() + static_cast<std::ptrdiff_t>(pos),
                      o.begin() + static_cast<std::ptrdiff_t>(pos + n));
        pos += n;
      }
      out.push_back(r);
    }
    o.erase(o.begin(), o.begin() + static_cast<std::ptrdiff_t>(pos));
    return out;
  }

  std::optional<Bytes> control(const Bytes& setup, const Bytes& out_data = {}) {
    const std::uint32_t seq = next_seq++;
    const bool in = (setup[0] & 0x80) != 0;
    const std::uint16_t len = static_cast<std::uint16_t>(setup[6] | (setup[7] << 8));
    if (in) in_seqs.insert(seq);
    send(submitBytes(seq, in ? kUsbipDirIn : kUsbipDirOut, 0, len, setup, out_data));
    auto r = rets();
    EXPECT_EQ(r.size(), 1u);
    if (r.size() != 1) return std::nullopt;
    EXPECT_EQ(r[0].header.seqnum, seq);
    if (static_cast<std::int32_t>(r[0].header.word[0]) != 0) return std::nullopt;
    return r[0].data;
  }

  std::uint32_t submitIn(std::int32_t length) {
    const std::uint32_t seq = next_seq++;
    in_seqs.insert(seq);
    send(submitBytes(seq, kUsbipDirIn, 1, length, Bytes(8, 0)));
    return seq;
  }

  UsbipDeviceModel model;
  fw::usb::UsbDevice device;
  std::uint32_t next_seq = 1;
  std::set<std::uint32_t> in_seqs;
};

Bytes setup(std::uint8_t t, std::uint8_t r, std::uint16_t v, std::uint16_t i, std::uint16_t l) {
  return {t,
          r,
          static_cast<std::uint8_t>(v),
          static_cast<std::uint8_t>(v >> 8),
          static_cast<std::uint8_t>(i),
          static_cast<std::uint8_t>(i >> 8),
          static_cast<std::uint8_t>(l),
          static_cast<std::uint8_t>(l >> 8)};
}

TEST(UsbipModelTest, HeaderGoldenBytes) {
  const Bytes cmd = {
      0,    0, 0, 1, 0, 0, 0,  5,  0, 1, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0,  // basic
      0,    0, 2, 0, 0, 0, 0,  18, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,  // flags, len, sf, np, interval
      0x80, 6, 0, 1, 0, 0, 18, 0};                                      // setup
  ASSERT_EQ(cmd.size(), kUsbipHeaderBytes);
  const UsbipHeader h = UsbipHeader::decode(cmd.data());
  EXPECT_EQ(h.command, kUsbipCmdSubmit);
  EXPECT_EQ(h.seqnum, 5u);
  EXPECT_EQ(h.devid, 0x00010002u);
  EXPECT_EQ(h.direction, kUsbipDirIn);
  EXPECT_EQ(h.ep, 0u);
  EXPECT_EQ(h.word[0], 0x200u);
  EXPECT_EQ(h.word[1], 18u);
  EXPECT_EQ(h.setup[1], 6);
  Bytes again(kUsbipHeaderBytes);
  h.encode(again.data());
  EXPECT_EQ(again, cmd);

  Kernel k;
  k.in_seqs.insert(5);
  k.send(cmd);
  auto& out = k.model.output();
  ASSERT_EQ(out.size(), kUsbipHeaderBytes + 18);
  const Bytes ret_header(out.begin(), out.begin() + kUsbipHeaderBytes);
  Bytes expected = {0, 0, 0, 3, 0, 0, 0, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};  // RET_SUBMIT, seq 5
  for (std::uint32_t w : {0u, 18u, 0u, 0u, 0u}) {  // status, actual, sf, np, ec
    const Bytes b = be32(w);
    expected.insert(expected.end(), b.begin(), b.end());
  }
  expected.resize(kUsbipHeaderBytes, 0);
  EXPECT_EQ(ret_header, expected);
  EXPECT_EQ(out[kUsbipHeaderBytes], 18);  // bLength of the device descriptor
  EXPECT_EQ(out[kUsbipHeaderBytes + 1], 1);
}

TEST(UsbipModelTest, EnumeratesWithoutSeeingSetAddress) {
  Kernel k;
  EXPECT_EQ(k.model.address(), 2);  // the model replayed SET_ADDRESS at attach
  auto d = k.control(setup(0x80, 6, 0x0100, 0, 18));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->size(), 18u);
  auto c = k.control(setup(0x80, 6, 0x0200, 0, 255));
  ASSERT_TRUE(c);
  EXPECT_EQ(c->size(), 50u);
  EXPECT_TRUE(k.control(setup(0x00, 9, 1, 0, 0)));
  EXPECT_TRUE(k.device.connected());
  // A stalled request comes back as -EPIPE.
  const std::uint32_t seq = k.next_seq++;
  k.in_seqs.insert(seq);
  k.send(k.submitBytes(seq, kUsbipDirIn, 0, 10, setup(0x80, 6, 0x0600, 0, 10)));
  auto r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(static_cast<std::int32_t>(r[0].header.word[0]), kUsbipEpipe);
  EXPECT_TRUE(k.control(setup(0x80, 6, 0x0100, 0, 18)));  // and EP0 works again
}

TEST(UsbipModelTest, StreamsThroughBulkInUrbs) {
  Kernel k;
  ASSERT_TRUE(k.control(setup(0x00, 9, 1, 0, 0)));
  for (int i = 0; i < 4; ++i) k.submitIn(256);
  EXPECT_TRUE(k.rets().empty());  // nothing to send yet: URBs wait
  Bytes msg(300);
  for (std::size_t i = 0; i < msg.size(); ++i) msg[i] = static_cast<std::uint8_t>(i);
  ASSERT_TRUE(k.device.write(msg.data(), msg.size()).isOk());
  k.model.process();
  auto r = k.rets();
  ASSERT_EQ(r.size(), 2u);  // 256 (full URB) + 44 (short packet)
  EXPECT_EQ(r[0].data.size(), 256u);
  EXPECT_EQ(r[1].data.size(), 44u);
  Bytes got = r[0].data;
  got.insert(got.end(), r[1].data.begin(), r[1].data.end());
  EXPECT_EQ(got, msg);
  // 128 bytes: two full packets, then a ZLP completes the URB.
  ASSERT_TRUE(k.device.write(msg.data(), 128).isOk());
  k.model.process();
  r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].data.size(), 128u);
  EXPECT_EQ(k.model.pendingInUrbs(), 1u);
}

TEST(UsbipModelTest, CommandsThroughBulkOutWithBackPressure) {
  Kernel k;
  ASSERT_TRUE(k.control(setup(0x00, 9, 1, 0, 0)));
  Bytes cmd(1000);
  for (std::size_t i = 0; i < cmd.size(); ++i) cmd[i] = static_cast<std::uint8_t>(i * 3);
  k.send(
      k.submitBytes(k.next_seq++, kUsbipDirOut, 1, static_cast<std::int32_t>(cmd.size()), Bytes(8, 0), cmd));
  EXPECT_TRUE(k.rets().empty());  // the stack's 512-byte buffer is full: the URB waits (NAK)
  Bytes got(2000);
  std::size_t n = 0;
  for (int i = 0; i < 10; ++i) {
    n += k.device.read(got.data() + n, got.size() - n);
    k.model.process();
  }
  got.resize(n);
  EXPECT_EQ(got, cmd);
  auto r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].header.word[0], 0u);
  EXPECT_EQ(r[0].header.word[1], 1000u);
}

TEST(UsbipModelTest, HaltFailsUrbsUntilCleared) {
  Kernel k;
  ASSERT_TRUE(k.control(setup(0x00, 9, 1, 0, 0)));
  const std::uint32_t pending = k.submitIn(512);
  const std::uint32_t halt = k.next_seq++;
  k.send(k.submitBytes(halt, kUsbipDirOut, 0, 0, setup(0x02, 3, 0, 0x81, 0)));  // SET_FEATURE(HALT)
  auto r = k.rets();
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].header.seqnum, pending);
  EXPECT_EQ(static_cast<std::int32_t>(r[0].header.word[0]), kUsbipEpipe);
  EXPECT_EQ(r[1].header.seqnum, halt);
  EXPECT_EQ(r[1].header.word[0], 0u);
  Bytes msg(10, 0x42);
  ASSERT_TRUE(k.device.write(msg.data(), msg.size()).isOk());
  k.submitIn(512);
  r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(static_cast<std::int32_t>(r[0].header.word[0]), kUsbipEpipe);  // still halted
  ASSERT_TRUE(k.control(setup(0x02, 1, 0, 0x81, 0)));                      // CLEAR_FEATURE(HALT)
  k.submitIn(512);
  r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].header.word[0], 0u);
  EXPECT_EQ(r[0].data, msg);  // nothing queued during the halt was lost
}

TEST(UsbipModelTest, UnlinkOfPendingAndCompletedUrbs) {
  Kernel k;
  ASSERT_TRUE(k.control(setup(0x00, 9, 1, 0, 0)));
  const std::uint32_t a = k.submitIn(512);
  UsbipHeader u;
  u.command = kUsbipCmdUnlink;
  u.seqnum = 100;
  u.word[0] = a;
  Bytes b(kUsbipHeaderBytes);
  u.encode(b.data());
  k.send(b);
  auto r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].header.command, kUsbipRetUnlink);
  EXPECT_EQ(r[0].header.seqnum, 100u);
  EXPECT_EQ(static_cast<std::int32_t>(r[0].header.word[0]), kUsbipEconnreset);
  EXPECT_EQ(k.model.pendingInUrbs(), 0u);
  u.seqnum = 101;  // unlinking it again: already gone → status 0
  u.encode(b.data());
  k.send(b);
  r = k.rets();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].header.word[0], 0u);
}

TEST(UsbipModelTest, RejectsGarbage) {
  Kernel k;
  Bytes junk(kUsbipHeaderBytes, 0xEE);
  EXPECT_FALSE(k.model.receive(junk));
  EXPECT_EQ(k.model.counters().protocol_errors, 1u);
}

}  // namespace
}  // namespace selftouch::fwsim
