// USB/IP device model: plays the USB device controller for the portable USB stack
// (fw::usb::UsbDevice) and speaks the USB/IP protocol to a Linux kernel's vhci_hcd, so that the
// firmware's own USB logic, compiled for the host, appears as a real USB device to the kernel
// (lsusb, libusb, dfu-util). Host only (tests and `selftouch-fw-sim-usbip`).
//
// Protocol (Linux Documentation/usb/usbip_protocol.rst), all header fields big-endian (network
// order) except the 8 setup bytes, which are the USB setup packet as is; every header is 48 bytes:
//
//   basic header (20 bytes): command u32 | seqnum u32 | devid u32 | direction u32 (0 OUT, 1 IN) | ep u32
//   CMD_SUBMIT (1): basic | transfer_flags u32 | transfer_buffer_length s32 | start_frame s32 |
//                   number_of_packets s32 | interval s32 | setup[8]; then the OUT data
//                   (transfer_buffer_length bytes) when direction is OUT
//   RET_SUBMIT (3): basic (devid, direction, ep = 0) | status s32 (0 or -errno) | actual_length s32 |
//                   start_frame s32 | number_of_packets s32 | error_count s32 | 8 bytes padding;
//                   then actual_length bytes when the URB was IN
//   CMD_UNLINK (2): basic | unlink_seqnum u32 | 24 bytes padding
//   RET_UNLINK (4): basic | status s32 (-ECONNRESET when the URB was unlinked, 0 when it had already
//                   completed) | 24 bytes padding
//
// The OP_REQ/REP_* handshake of usbipd is not needed: the socket is attached through sysfs
// (`<port> <fd> <devid> <speed>` into /sys/devices/platform/vhci_hcd.0/attach).
//
// vhci_hcd answers SET_ADDRESS itself (it never reaches the device), so attach() resets the stack
// and delivers a SET_ADDRESS setup packet to it, as the silicon would have seen it.
//
// Transfers: control URBs run to completion at once (the stack answers synchronously). Bulk IN URBs
// wait until the stack hands packets over; a URB completes on a short packet (or ZLP) or when full.
// Bulk OUT URBs are fed to the stack one 64-byte packet at a time whenever it arms the endpoint, so a
// busy firmware NAKs the host exactly as on silicon. A halted endpoint fails its empty URBs with
// -EPIPE (a partly filled IN URB completes with its data first).
//
// Threading: single-threaded; the owner feeds socket bytes with receive(), runs process() and
// writes output() back.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <vector>

#include "selftouch/fw/usb/device.hpp"

namespace selftouch::fwsim {

inline constexpr std::uint32_t kUsbipCmdSubmit = 0x00000001;
inline constexpr std::uint32_t kUsbipCmdUnlink = 0x00000002;
inline constexpr std::uint32_t kUsbipRetSubmit = 0x00000003;
inline constexpr std::uint32_t kUsbipRetUnlink = 0x00000004;
inline constexpr std::size_t kUsbipHeaderBytes = 48;
inline constexpr std::uint32_t kUsbipDirOut = 0;
inline constexpr std::uint32_t kUsbipDirIn = 1;
inline constexpr std::int32_t kUsbipEpipe = -32;        // -EPIPE: endpoint stalled
inline constexpr std::int32_t kUsbipEconnreset = -104;  // -ECONNRESET: unlinked
inline constexpr std::int32_t kUsbipEoverflow = -75;    // -EOVERFLOW: packet larger than the buffer left
inline constexpr std::int32_t kUsbipEproto = -71;       // -EPROTO: the device did not answer

/// One 48-byte USB/IP header (any of the four commands), decoded.
struct UsbipHeader {
  std::uint32_t command = 0;
  std::uint32_t seqnum = 0;
  std::uint32_t devid = 0;
  std::uint32_t direction = 0;
  std::uint32_t ep = 0;
  // CMD_SUBMIT / RET_SUBMIT / CMD_UNLINK / RET_UNLINK specific words (5 × 32 bit after the basic
  // header): CMD_SUBMIT: transfer_flags, transfer_buffer_length, start_frame, number_of_packets,
  // interval; RET_SUBMIT: status, actual_length, start_frame, number_of_packets, error_count;
  // CMD_UNLINK: unlink_seqnum, 0...; RET_UNLINK: status, 0...
  std::uint32_t word[5] = {};
  std::uint8_t setup[8] = {};  // CMD_SUBMIT only (RET_SUBMIT: padding)

  static UsbipHeader decode(const std::uint8_t* in);
  void encode(std::uint8_t* out) const;
};

struct UsbipCounters {
  std::uint64_t submits = 0;
  std::uint64_t unlinks = 0;
  std::uint64_t control_urbs = 0;
  std::uint64_t bulk_in_urbs = 0;
  std::uint64_t bulk_out_urbs = 0;
  std::uint64_t bulk_in_bytes = 0;
  std::uint64_t stalls = 0;
  std::uint64_t protocol_errors = 0;
};

class UsbipDeviceModel final : public fw::usb::UsbDriver {
 public:
  UsbipDeviceModel() = default;
  /// The stack this model drives (constructed with this model as its driver).
  void setDevice(fw::usb::UsbDevice* device) { device_ = device; }

  /// A (re)attach: forgets pending URBs and partial input, resets the stack and gives it SET_ADDRESS.
  void attach(std::uint8_t address);
  /// Bytes from the kernel. Returns false on a malformed stream (unknown command, bad length):
  /// the connection should then be dropped.
  bool receive(std::span<const std::uint8_t> bytes);
  /// Moves data between the pending URBs and the stack (call after receive() and after the
  /// firmware wrote to the stream).
  void process();
  /// Bytes to send to the kernel; the caller clears what it has written.
  std::vector<std::uint8_t>& output() { return output_; }

  [[nodiscard]] const UsbipCounters& counters() const { return counters_; }
  [[nodiscard]] std::uint8_t address() const { return address_; }
  [[nodiscard]] std::size_t pendingInUrbs() const { return in_urbs_.size(); }

  // ---- fw::usb::UsbDriver ----
  void setAddress(std::uint8_t address) override { address_ = address; }
  void openEndpoint(std::uint8_t ep_addr, fw::usb::EndpointType type,
                    std::uint16_t max_packet_bytes) override;
  void closeEndpoints() override;
  void transmit(std::uint8_t ep_addr, const std::uint8_t* data, std::uint16_t size) override;
  void flush(std::uint8_t ep_addr) override;
  void armReceive(std::uint8_t ep_addr, std::uint16_t max_bytes) override;
  void stall(std::uint8_t ep_addr) override;
  void clearStall(std::uint8_t ep_addr) override;

 private:
  struct Urb {
    UsbipHeader cmd;
    std::vector<std::uint8_t> data;  // OUT: what to send; IN: what was received
    std::size_t offset = 0;          // OUT: bytes handed to the stack
    std::size_t length = 0;          // transfer_buffer_length
  };
  struct Endpoint {
    bool open = false;
    bool stalled = false;
    std::optional<std::vector<std::uint8_t>> packet;  // IN packet handed over by the stack
    std::optional<std::uint16_t> armed;               // OUT: armed for this many bytes
  };

  void handleSubmit(Urb urb);
  void handleUnlink(const UsbipHeader& cmd);
  void runControl(const Urb& urb);
  void completeIn(Urb& urb, std::int32_t status);
  void completeOut(const Urb& urb, std::int32_t status, std::size_t actual);
  void sendRet(const UsbipHeader& cmd, std::int32_t status, std::span<const std::uint8_t> data,
               std::size_t actual_length);
  Endpoint& ep(std::uint8_t ep_addr) { return eps_[(ep_addr & 0x0Fu) + ((ep_addr & 0x80u) != 0 ? 16u : 0u)]; }

  fw::usb::UsbDevice* device_ = nullptr;
  std::uint8_t address_ = 0;
  Endpoint eps_[32];
  std::deque<Urb> in_urbs_;   // bulk IN EP1, oldest first
  std::deque<Urb> out_urbs_;  // bulk OUT EP1
  std::vector<std::uint8_t> input_;
  std::vector<std::uint8_t> output_;
  UsbipCounters counters_;
};

}  // namespace selftouch::fwsim
