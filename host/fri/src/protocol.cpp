#include "selftouch/fri/protocol.hpp"

#include <bit>
#include <limits>

namespace selftouch::fri {
namespace {

static_assert(sizeof(float) == 4 && std::numeric_limits<float>::is_iec559, "FRI needs IEEE-754 binary32");

class Writer {
 public:
  explicit Writer(std::span<std::uint8_t> out) : out_(out) {}
  void u16(std::uint16_t v) {
    out_[pos_++] = static_cast<std::uint8_t>(v & 0xFFU);
    out_[pos_++] = static_cast<std::uint8_t>(v >> 8U);
  }
  void u32(std::uint32_t v) {
    for (unsigned i = 0; i < 4; ++i) out_[pos_++] = static_cast<std::uint8_t>((v >> (8U * i)) & 0xFFU);
  }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void f32(float v) { u32(std::bit_cast<std::uint32_t>(v)); }
  template <std::size_t N>
  void f32s(const std::array<float, N>& a) {
    for (const float v : a) f32(v);
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }

 private:
  std::span<std::uint8_t> out_;
  std::size_t pos_ = 0;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> in) : in_(in) {}
  std::uint16_t u16() {
    const auto v = static_cast<std::uint16_t>(in_[pos_] | (in_[pos_ + 1] << 8U));
    pos_ += 2;
    return v;
  }
  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (unsigned i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(in_[pos_ + i]) << (8U * i);
    pos_ += 4;
    return v;
  }
  std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
  float f32() { return std::bit_cast<float>(u32()); }
  template <std::size_t N>
  void f32s(std::array<float, N>& a) {
    for (float& v : a) v = f32();
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }

 private:
  std::span<const std::uint8_t> in_;
  std::size_t pos_ = 0;
};

void writeHeader(Writer& w, const Header& h) {
  w.u16(h.send_seq_count);
  w.u16(h.refl_seq_count);
  w.u16(h.packet_size);
  w.u16(h.datagram_id);
}
void readHeader(Reader& r, Header& h) {
  h.send_seq_count = r.u16();
  h.refl_seq_count = r.u16();
  h.packet_size = r.u16();
  h.datagram_id = r.u16();
}

void writeKrl(Writer& w, const KrlData& k) {
  w.f32s(k.real_data);
  for (const std::int32_t v : k.int_data) w.i32(v);
  w.u16(k.bool_data);
  w.u16(k.fill);
}
void readKrl(Reader& r, KrlData& k) {
  r.f32s(k.real_data);
  for (std::int32_t& v : k.int_data) v = r.i32();
  k.bool_data = r.u16();
  k.fill = r.u16();
}

Status checkHeader(std::span<const std::uint8_t> in, std::size_t size, std::uint16_t id) {
  if (in.size() != size) return StatusCode::kDataLoss;
  Reader r(in);
  Header h;
  readHeader(r, h);
  if (h.datagram_id != id) return StatusCode::kUnimplemented;
  if (h.packet_size != size) return StatusCode::kInvalidArgument;
  return Status::ok();
}

}  // namespace

const char* toString(FriState s) {
  switch (s) {
    case FriState::kInvalid:
      return "invalid";
    case FriState::kOff:
      return "off";
    case FriState::kMonitor:
      return "monitor";
    case FriState::kCommand:
      return "command";
  }
  return "unknown";
}

const char* toString(FriQuality q) {
  switch (q) {
    case FriQuality::kInvalid:
      return "invalid";
    case FriQuality::kUnacceptable:
      return "unacceptable";
    case FriQuality::kBad:
      return "bad";
    case FriQuality::kOk:
      return "ok";
    case FriQuality::kPerfect:
      return "perfect";
  }
  return "unknown";
}

void encodeMsr(const MsrPacket& m, std::span<std::uint8_t, kMsrSize> out) {
  Writer w(out);
  writeHeader(w, m.head);
  writeKrl(w, m.krl);
  w.f32(m.intf.timestamp_s);
  w.u16(static_cast<std::uint16_t>(m.intf.state));
  w.u16(static_cast<std::uint16_t>(m.intf.quality));
  w.f32(m.intf.desired_msr_sample_time_s);
  w.f32(m.intf.desired_cmd_sample_time_s);
  w.f32(m.intf.safety_limits);
  w.f32(m.intf.stat.answer_rate);
  w.f32(m.intf.stat.latency_s);
  w.f32(m.intf.stat.jitter_s);
  w.f32(m.intf.stat.miss_rate);
  w.u32(m.intf.stat.miss_counter);
  w.u16(m.robot.power);
  w.u16(static_cast<std::uint16_t>(m.robot.control));
  w.u16(m.robot.error);
  w.u16(m.robot.warning);
  w.f32s(m.robot.temperature);
  const RobotData& d = m.data;
  w.f32s(d.msr_jnt_pos);
  w.f32s(d.msr_cart_pos);
  w.f32s(d.cmd_jnt_pos);
  w.f32s(d.cmd_jnt_pos_fri_offset);
  w.f32s(d.cmd_cart_pos);
  w.f32s(d.cmd_cart_pos_fri_offset);
  w.f32s(d.msr_jnt_trq);
  w.f32s(d.est_ext_jnt_trq);
  w.f32s(d.est_ext_tcp_ft);
  w.f32s(d.jacobian);
  w.f32s(d.mass_matrix);
  w.f32s(d.gravity);
}

void encodeCmd(const CmdPacket& c, std::span<std::uint8_t, kCmdSize> out) {
  Writer w(out);
  writeHeader(w, c.head);
  writeKrl(w, c.krl);
  w.u32(c.cmd.cmd_flags);
  w.f32s(c.cmd.jnt_pos);
  w.f32s(c.cmd.cart_pos);
  w.f32s(c.cmd.add_jnt_trq);
  w.f32s(c.cmd.add_tcp_ft);
  w.f32s(c.cmd.jnt_stiffness);
  w.f32s(c.cmd.jnt_damping);
  w.f32s(c.cmd.cart_stiffness);
  w.f32s(c.cmd.cart_damping);
}

Status decodeMsr(std::span<const std::uint8_t> in, MsrPacket& out) {
  if (const Status s = checkHeader(in, kMsrSize, kDatagramIdMsr); !s.isOk()) return s;
  MsrPacket m;
  Reader r(in);
  readHeader(r, m.head);
  readKrl(r, m.krl);
  m.intf.timestamp_s = r.f32();
  m.intf.state = static_cast<FriState>(static_cast<std::int16_t>(r.u16()));
  m.intf.quality = static_cast<FriQuality>(static_cast<std::int16_t>(r.u16()));
  m.intf.desired_msr_sample_time_s = r.f32();
  m.intf.desired_cmd_sample_time_s = r.f32();
  m.intf.safety_limits = r.f32();
  m.intf.stat.answer_rate = r.f32();
  m.intf.stat.latency_s = r.f32();
  m.intf.stat.jitter_s = r.f32();
  m.intf.stat.miss_rate = r.f32();
  m.intf.stat.miss_counter = r.u32();
  m.robot.power = r.u16();
  m.robot.control = static_cast<FriControl>(r.u16());
  m.robot.error = r.u16();
  m.robot.warning = r.u16();
  r.f32s(m.robot.temperature);
  RobotData& d = m.data;
  r.f32s(d.msr_jnt_pos);
  r.f32s(d.msr_cart_pos);
  r.f32s(d.cmd_jnt_pos);
  r.f32s(d.cmd_jnt_pos_fri_offset);
  r.f32s(d.cmd_cart_pos);
  r.f32s(d.cmd_cart_pos_fri_offset);
  r.f32s(d.msr_jnt_trq);
  r.f32s(d.est_ext_jnt_trq);
  r.f32s(d.est_ext_tcp_ft);
  r.f32s(d.jacobian);
  r.f32s(d.mass_matrix);
  r.f32s(d.gravity);
  if (r.pos() != kMsrSize) return StatusCode::kInternal;
  out = m;
  return Status::ok();
}

Status decodeCmd(std::span<const std::uint8_t> in, CmdPacket& out) {
  if (const Status s = checkHeader(in, kCmdSize, kDatagramIdCmd); !s.isOk()) return s;
  CmdPacket c;
  Reader r(in);
  readHeader(r, c.head);
  readKrl(r, c.krl);
  c.cmd.cmd_flags = r.u32();
  r.f32s(c.cmd.jnt_pos);
  r.f32s(c.cmd.cart_pos);
  r.f32s(c.cmd.add_jnt_trq);
  r.f32s(c.cmd.add_tcp_ft);
  r.f32s(c.cmd.jnt_stiffness);
  r.f32s(c.cmd.jnt_damping);
  r.f32s(c.cmd.cart_stiffness);
  r.f32s(c.cmd.cart_damping);
  if (r.pos() != kCmdSize) return StatusCode::kInternal;
  out = c;
  return Status::ok();
}

}  // namespace selftouch::fri
