// The ONE interface between the portable USB device stack (UsbDevice) and a USB device controller
// (TinyUSB's "dcd" split): the STM32 OTG FS driver (firmware/board) and the USB/IP device model
// (firmware/sim/usbip) both implement UsbDriver, and both deliver their events to UsbDevice through
// its on*() methods.
//
// Model: packets. The stack hands the driver at most one packet per IN endpoint at a time
// (transmit) and arms at most one packet per OUT endpoint (armReceive); the driver reports the
// packet's completion (UsbDevice::onInComplete / onOutPacket) before the stack queues the next one.
// A zero-length transmit is a ZLP. Endpoint 0 is handled like any other endpoint, except that
// setup packets arrive through UsbDevice::onSetup whether or not EP0 OUT is armed, and that a new
// setup packet cancels whatever EP0 had queued.
//
// Contexts: every UsbDriver call happens in the stack's context (the main loop on the MCU, the model's
// thread on the host). A driver that takes interrupts queues them and calls the UsbDevice events from
// that same context (interrupt handlers only queue, as DESIGN.md asks); it never calls UsbDevice from
// an interrupt handler.
#pragma once

#include <cstdint>

namespace selftouch::fw::usb {

enum class EndpointType : std::uint8_t { kControl = 0, kIsochronous = 1, kBulk = 2, kInterrupt = 3 };

/// Endpoint address helpers: bit 7 = direction (1 = IN, device → host).
constexpr std::uint8_t kDirIn = 0x80;
constexpr bool isIn(std::uint8_t ep_addr) { return (ep_addr & kDirIn) != 0; }
constexpr std::uint8_t epNumber(std::uint8_t ep_addr) { return ep_addr & 0x0Fu; }

class UsbDriver {
 public:
  /// SET_ADDRESS was received. The stack calls this BEFORE it queues the status stage; the driver
  /// must make the address effective for the transactions after that status stage (the STM32 OTG
  /// core does so by itself when DAD is written now; a model may simply record it).
  virtual void setAddress(std::uint8_t address) = 0;
  /// Opens a non-control endpoint (on SET_CONFIGURATION / SET_INTERFACE); resets its data toggle
  /// to DATA0 and clears a halt. Endpoint 0 is always open.
  virtual void openEndpoint(std::uint8_t ep_addr, EndpointType type, std::uint16_t max_packet_bytes) = 0;
  /// Closes every non-control endpoint (deconfigured, bus reset); pending packets are discarded.
  virtual void closeEndpoints() = 0;
  /// Queues one IN packet (size ≤ the endpoint's max packet size; 0 = ZLP). The data is copied or
  /// stays valid until the completion is reported.
  virtual void transmit(std::uint8_t ep_addr, const std::uint8_t* data, std::uint16_t size) = 0;
  /// Discards the IN packet queued with transmit() that the host has not taken yet (no completion
  /// is reported for it). No-op when none is queued.
  virtual void flush(std::uint8_t ep_addr) = 0;
  /// Allows one OUT packet of up to `max_bytes` on the endpoint (until then the host is NAKed).
  virtual void armReceive(std::uint8_t ep_addr, std::uint16_t max_bytes) = 0;
  /// Halts an endpoint (host gets STALL) and discards its pending packet; for ep 0 / 0x80 the stall
  /// lasts until the next setup packet.
  virtual void stall(std::uint8_t ep_addr) = 0;
  /// Clears a halt and resets the endpoint's data toggle to DATA0.
  virtual void clearStall(std::uint8_t ep_addr) = 0;

 protected:
  ~UsbDriver() = default;
};

}  // namespace selftouch::fw::usb
