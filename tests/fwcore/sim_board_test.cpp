#include "selftouch/fwsim/sim_board.hpp"

#include <gtest/gtest.h>

namespace selftouch::fwsim {
namespace {

TEST(SimUsbLink, BackPressureIsAllOrNothing) {
  SimUsbLink usb(100, 16);
  std::uint8_t msg[40] = {};
  EXPECT_TRUE(usb.write(msg, 40).isOk());
  EXPECT_TRUE(usb.write(msg, 40).isOk());
  EXPECT_EQ(usb.write(msg, 40).code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(usb.txPending(), 80u);
  EXPECT_EQ(usb.write(msg, 101).code(), StatusCode::kInvalidArgument);
  std::vector<std::uint8_t> out;
  EXPECT_EQ(usb.takeTx(out), 80u);
  EXPECT_TRUE(usb.write(msg, 40).isOk());
  usb.setConnected(false);
  EXPECT_EQ(usb.write(msg, 1).code(), StatusCode::kUnavailable);
  const std::uint8_t cmd[10] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_TRUE(usb.hostWrite(cmd));
  EXPECT_FALSE(usb.hostWrite(cmd));  // 16-byte RX buffer
  std::uint8_t rd[4];
  EXPECT_EQ(usb.read(rd, 4), 4u);
  EXPECT_EQ(rd[3], 4);
  EXPECT_EQ(usb.read(rd, 4), 4u);
  EXPECT_EQ(usb.read(rd, 4), 2u);
  EXPECT_EQ(rd[1], 10);
}

TEST(SimCanLink, MailboxesFreeAsFramesLeaveTheBus) {
  SimClock clock;
  SimCanLink can(clock, 1000000, 3);
  hal::CanFrame f;
  f.dlc = 8;
  EXPECT_TRUE(can.send(f).isOk());
  EXPECT_TRUE(can.send(f).isOk());
  EXPECT_TRUE(can.send(f).isOk());
  EXPECT_EQ(can.send(f).code(), StatusCode::kResourceExhausted);
  std::vector<hal::CanFrame> sent;
  EXPECT_EQ(can.takeSent(sent), 0u);
  clock.advance(140);  // one worst-case 8-byte frame at 1 Mbit/s is 135 bits incl. interframe space
  EXPECT_EQ(can.takeSent(sent), 1u);
  EXPECT_TRUE(can.send(f).isOk());
  clock.advance(10000);
  EXPECT_EQ(can.takeSent(sent), 3u);
  EXPECT_EQ(can.busBits(), 4u * 135u);
  can.setBusOff(true);
  EXPECT_EQ(can.send(f).code(), StatusCode::kUnavailable);
  hal::CanFrame in;
  EXPECT_FALSE(can.receive(in));
  f.id = 0x123;
  EXPECT_TRUE(can.inject(f));
  EXPECT_TRUE(can.receive(in));
  EXPECT_EQ(in.id, 0x123u);
}

TEST(SimSettingsStore, LoadStoreAndFailures) {
  SimSettingsStore s(8);
  std::uint8_t buf[8];
  std::size_t n = 0;
  EXPECT_EQ(s.load(buf, 8, n).code(), StatusCode::kUnavailable);
  const std::uint8_t blob[5] = {1, 2, 3, 4, 5};
  EXPECT_TRUE(s.store(blob, 5).isOk());
  EXPECT_TRUE(s.load(buf, 8, n).isOk());
  EXPECT_EQ(n, 5u);
  EXPECT_EQ(buf[4], 5);
  EXPECT_EQ(s.load(buf, 4, n).code(), StatusCode::kOutOfRange);
  std::uint8_t big[9] = {};
  EXPECT_EQ(s.store(big, 9).code(), StatusCode::kOutOfRange);
  s.failNextStore();
  EXPECT_EQ(s.store(blob, 5).code(), StatusCode::kInternal);
}

}  // namespace
}  // namespace selftouch::fwsim
