#include "selftouch/fwsim/usbip_model.hpp"

#include <algorithm>

namespace selftouch::fwsim {
namespace {

std::uint32_t getBe32(const std::uint8_t* p) {
  return (static_cast<std::uint32_t>(p[0]) << 24) | (static_cast<std::uint32_t>(p[1]) << 16) |
         (static_cast<std::uint32_t>(p[2]) << 8) | p[3];
}
void putBe32(std::uint8_t* p, std::uint32_t v) {
  p[0] = static_cast<std::uint8_t>(v >> 24);
  p[1] = static_cast<std::uint8_t>(v >> 16);
  p[2] = static_cast<std::uint8_t>(v >> 8);
  p[3] = static_cast<std::uint8_t>(v);
}

constexpr std::size_t kMaxTransferBytes = 1u << 20;  // far above what libusb/the kernel submit here

}  // namespace

UsbipHeader UsbipHeader::decode(const std::uint8_t* in) {
  UsbipHeader h;
  h.command = getBe32(in);
  h.seqnum = getBe32(in + 4);
  h.devid = getBe32(in + 8);
  h.direction = getBe32(in + 12);
  h.ep = getBe32(in + 16);
  for (int i = 0; i < 5; ++i) h.word[i] = getBe32(in + 20 + 4 * i);
  std::copy(in + 40, in + 48, h.setup);
  return h;
}

void UsbipHeader::encode(std::uint8_t* out) const {
  putBe32(out, command);
  putBe32(out + 4, seqnum);
  putBe32(out + 8, devid);
  putBe32(out + 12, direction);
  putBe32(out + 16, ep);
  for (int i = 0; i < 5; ++i) putBe32(out + 20 + 4 * i, word[i]);
  std::copy(setup, setup + 8, out + 40);
}

void UsbipDeviceModel::attach(std::uint8_t address) {
  in_urbs_.clear();
  out_urbs_.clear();
  input_.clear();
  output_.clear();
  for (auto& e : eps_) e = Endpoint{};
  ep(0x00).open = true;
  ep(0x80).open = true;
  if (device_ == nullptr) return;
  device_->onBusReset();
  // vhci_hcd handles SET_ADDRESS itself; give the stack the request the silicon would have seen.
  const std::uint8_t set_address[8] = {0x00, 5, address, 0, 0, 0, 0, 0};
  device_->onSetup(set_address);
  if (ep(0x80).packet) {
    ep(0x80).packet.reset();
    device_->onInComplete(0x80);
  }
}

bool UsbipDeviceModel::receive(std::span<const std::uint8_t> bytes) {
  input_.insert(input_.end(), bytes.begin(), bytes.end());
  std::size_t pos = 0;
  bool ok = true;
  while (input_.size() - pos >= kUsbipHeaderBytes) {
    const UsbipHeader h = UsbipHeader::decode(input_.data() + pos);
    if (h.command == kUsbipCmdUnlink) {
      pos += kUsbipHeaderBytes;
      ++counters_.unlinks;
      handleUnlink(h);
      continue;
    }
    if (h.command != kUsbipCmdSubmit) {
      ++counters_.protocol_errors;
      ok = false;
      break;
    }
    const auto length = static_cast<std::int32_t>(h.word[1]);
    if (length < 0 || static_cast<std::size_t>(length) > kMaxTransferBytes ||
        (h.word[3] != 0 && h.word[3] != 0xFFFFFFFFu)) {
      ++counters_.protocol_errors;  // negative/huge length, or isochronous packets (none here)
      ok = false;
      break;
    }
    const std::size_t out_bytes = h.direction == kUsbipDirOut ? static_cast<std::size_t>(length) : 0;
    if (input_.size() - pos < kUsbipHeaderBytes + out_bytes) break;  // wait for the OUT data
    Urb urb;
    urb.cmd = h;
    urb.length = static_cast<std::size_t>(length);
    const auto* data = input_.data() + pos + kUsbipHeaderBytes;
    if (out_bytes > 0) urb.data.assign(data, data + out_bytes);
    pos += kUsbipHeaderBytes + out_bytes;
    ++counters_.submits;
    handleSubmit(std::move(urb));
  }
  input_.erase(input_.begin(), input_.begin() + static_cast<std::ptrdiff_t>(pos));
  process();
  return ok;
}

void UsbipDeviceModel::sendRet(const UsbipHeader& cmd, std::int32_t status,
                               std::span<const std::uint8_t> data, std::size_t actual_length) {
  UsbipHeader r;
  r.command = kUsbipRetSubmit;
  r.seqnum = cmd.seqnum;
  r.word[0] = static_cast<std::uint32_t>(status);
  r.word[1] = static_cast<std::uint32_t>(actual_length);
  r.word[2] = 0;  // start_frame
  r.word[3] = 0;  // number_of_packets: not isochronous
  r.word[4] = 0;  // error_count
  const std::size_t at = output_.size();
  output_.resize(at + kUsbipHeaderBytes);
  r.encode(output_.data() + at);
  output_.insert(output_.end(), data.begin(), data.end());
}

void UsbipDeviceModel::handleSubmit(Urb urb) {
  const auto ep_num = static_cast<std::uint8_t>(urb.cmd.ep & 0x0Fu);
  if (ep_num == 0) {
    ++counters_.control_urbs;
    runControl(urb);
    return;
  }
  const bool in = urb.cmd.direction == kUsbipDirIn;
  const auto addr = static_cast<std::uint8_t>(ep_num | (in ? 0x80u : 0u));
  Endpoint& e = ep(addr);
  if (!e.open) {
    ++counters_.protocol_errors;
    sendRet(urb.cmd, kUsbipEpipe, {}, 0);
    return;
  }
  if (e.stalled) {
    ++counters_.stalls;
    sendRet(urb.cmd, kUsbipEpipe, {}, 0);
    return;
  }
  if (in) {
    ++counters_.bulk_in_urbs;
    in_urbs_.push_back(std::move(urb));
  } else {
    ++counters_.bulk_out_urbs;
    out_urbs_.push_back(std::move(urb));
  }
}

void UsbipDeviceModel::handleUnlink(const UsbipHeader& cmd) {
  const std::uint32_t target = cmd.word[0];
  std::int32_t status = 0;  // already completed (its RET_SUBMIT went out before)
  for (auto* queue : {&in_urbs_, &out_urbs_}) {
    const auto it =
        std::find_if(queue->begin(), queue->end(), [&](const Urb& u) { return u.cmd.seqnum == target; });
    if (it != queue->end()) {
      queue->erase(it);
      status = kUsbipEconnreset;
      break;
    }
  }
  UsbipHeader r;
  r.command = kUsbipRetUnlink;
  r.seqnum = cmd.seqnum;
  r.word[0] = static_cast<std::uint32_t>(status);
  const std::size_t at = output_.size();
  output_.resize(at + kUsbipHeaderBytes);
  r.encode(output_.data() + at);
}

void UsbipDeviceModel::runControl(const Urb& urb) {
  if (device_ == nullptr) {
    sendRet(urb.cmd, kUsbipEproto, {}, 0);
    return;
  }
  Endpoint& in0 = ep(0x80);
  Endpoint& out0 = ep(0x00);
  in0.stalled = out0.stalled = false;  // a SETUP clears an EP0 stall
  in0.packet.reset();
  out0.armed.reset();
  device_->onSetup(urb.cmd.setup);
  const std::uint16_t w_length = static_cast<std::uint16_t>(urb.cmd.setup[6] | (urb.cmd.setup[7] << 8));
  const bool device_to_host = (urb.cmd.setup[0] & 0x80u) != 0;
  auto stalled = [&] { return in0.stalled || out0.stalled; };
  auto fail = [&](std::int32_t status) {
    if (status == kUsbipEpipe) ++counters_.stalls;
    sendRet(urb.cmd, status, {}, 0);
  };

  if (device_to_host && w_length > 0) {
    std::vector<std::uint8_t> data;
    const std::size_t limit = std::min<std::size_t>(w_length, urb.length);
    for (;;) {
      if (stalled()) return fail(kUsbipEpipe);
      if (!in0.packet) return fail(kUsbipEproto);
      std::vector<std::uint8_t> pkt = std::move(*in0.packet);
      in0.packet.reset();
      if (data.size() + pkt.size() > limit) return fail(kUsbipEoverflow);
      data.insert(data.end(), pkt.begin(), pkt.end());
      device_->onInComplete(0x80);
      if (pkt.size() < fw::usb::kMaxPacketBytes || data.size() >= limit) break;
    }
    if (out0.armed) {  // status stage: the host's zero-length OUT
      out0.armed.reset();
      device_->onOutPacket(0x00, nullptr, 0);
    }
    sendRet(urb.cmd, 0, data, data.size());
    return;
  }
  // Host-to-device (with or without data): data packets, then the device's ZLP status stage.
  std::size_t sent = 0;
  while (sent < urb.data.size()) {
    if (stalled()) return fail(kUsbipEpipe);
    if (!out0.armed) return fail(kUsbipEproto);
    out0.armed.reset();
    const std::size_t n = std::min<std::size_t>(fw::usb::kMaxPacketBytes, urb.data.size() - sent);
    device_->onOutPacket(0x00, urb.data.data() + sent, static_cast<std::uint16_t>(n));
    sent += n;
  }
  if (stalled()) return fail(kUsbipEpipe);
  if (!in0.packet || !in0.packet->empty()) return fail(kUsbipEproto);
  in0.packet.reset();
  device_->onInComplete(0x80);
  sendRet(urb.cmd, 0, {}, sent);
}

void UsbipDeviceModel::completeIn(Urb& urb, std::int32_t status) {
  counters_.bulk_in_bytes += urb.data.size();
  sendRet(urb.cmd, status, urb.data, urb.data.size());
}

void UsbipDeviceModel::completeOut(const Urb& urb, std::int32_t status, std::size_t actual) {
  sendRet(urb.cmd, status, {}, actual);
}

void UsbipDeviceModel::process() {
  if (device_ == nullptr) return;
  // Bulk IN: move packets into the oldest URB; a short packet or a full URB completes it.
  for (;;) {
    Endpoint& in1 = ep(fw::usb::kStreamInEndpoint);
    if (in_urbs_.empty() || !in1.packet || in1.stalled) break;
    Urb& urb = in_urbs_.front();
    if (urb.data.size() + in1.packet->size() > urb.length) {
      // Only a URB whose length is not a multiple of 64 gets here (libusb never submits one).
      completeIn(urb, kUsbipEoverflow);
      in_urbs_.pop_front();
      continue;
    }
    const std::size_t n = in1.packet->size();
    urb.data.insert(urb.data.end(), in1.packet->begin(), in1.packet->end());
    in1.packet.reset();
    device_->onInComplete(fw::usb::kStreamInEndpoint);  // may hand over the next packet at once
    if (n < fw::usb::kMaxPacketBytes || urb.data.size() >= urb.length) {
      completeIn(urb, 0);
      in_urbs_.pop_front();
    }
  }
  // Bulk OUT: one packet whenever the stack armed the endpoint.
  for (;;) {
    Endpoint& out1 = ep(fw::usb::kCommandOutEndpoint);
    if (out_urbs_.empty() || !out1.armed || out1.stalled) break;
    Urb& urb = out_urbs_.front();
    const std::size_t n =
        std::min<std::size_t>({fw::usb::kMaxPacketBytes, *out1.armed, urb.data.size() - urb.offset});
    out1.armed.reset();
    device_->onOutPacket(fw::usb::kCommandOutEndpoint, urb.data.data() + urb.offset,
                         static_cast<std::uint16_t>(n));
    urb.offset += n;
    // A transfer ends with a short packet; a zero-length URB is one ZLP.
    if (urb.offset >= urb.data.size() &&
        (n < fw::usb::kMaxPacketBytes || urb.data.empty() || urb.offset == urb.length)) {
      completeOut(urb, 0, urb.offset);
      out_urbs_.pop_front();
    }
  }
}

void UsbipDeviceModel::openEndpoint(std::uint8_t ep_addr, fw::usb::EndpointType, std::uint16_t) {
  Endpoint& e = ep(ep_addr);
  e = Endpoint{};
  e.open = true;
}

void UsbipDeviceModel::closeEndpoints() {
  for (std::uint8_t n = 1; n < 16; ++n) {
    ep(n) = Endpoint{};
    ep(static_cast<std::uint8_t>(n | 0x80u)) = Endpoint{};
  }
  // URBs of a configuration that is gone fail (the kernel does not keep any across SET_CONFIGURATION).
  for (auto& u : in_urbs_) completeIn(u, kUsbipEpipe);
  for (auto& u : out_urbs_) completeOut(u, kUsbipEpipe, u.offset);
  in_urbs_.clear();
  out_urbs_.clear();
}

void UsbipDeviceModel::transmit(std::uint8_t ep_addr, const std::uint8_t* data, std::uint16_t size) {
  ep(ep_addr).packet = std::vector<std::uint8_t>(data, data + size);
}

void UsbipDeviceModel::flush(std::uint8_t ep_addr) { ep(ep_addr).packet.reset(); }

void UsbipDeviceModel::armReceive(std::uint8_t ep_addr, std::uint16_t max_bytes) {
  ep(ep_addr).armed = max_bytes;
}

void UsbipDeviceModel::stall(std::uint8_t ep_addr) {
  Endpoint& e = ep(ep_addr);
  e.stalled = true;
  e.packet.reset();
  e.armed.reset();
  if ((ep_addr & 0x0Fu) == 0) return;
  auto& queue = (ep_addr & 0x80u) != 0 ? in_urbs_ : out_urbs_;
  for (auto& u : queue) {
    ++counters_.stalls;
    if ((ep_addr & 0x80u) != 0) {
      completeIn(u, u.data.empty() ? kUsbipEpipe : 0);  // data already moved is delivered, not lost
    } else {
      completeOut(u, kUsbipEpipe, u.offset);
    }
  }
  queue.clear();
}

void UsbipDeviceModel::clearStall(std::uint8_t ep_addr) { ep(ep_addr).stalled = false; }

}  // namespace selftouch::fwsim
