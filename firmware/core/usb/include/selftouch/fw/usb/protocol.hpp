// USB 2.0 chapter 9 and DFU 1.1 constants, and the setup packet (freestanding, constexpr).
#pragma once

#include <cstdint>

namespace selftouch::fw::usb {

/// The 8-byte SETUP packet (USB 2.0 §9.3), decoded from little-endian bytes.
struct SetupPacket {
  std::uint8_t bm_request_type = 0;
  std::uint8_t b_request = 0;
  std::uint16_t w_value = 0;
  std::uint16_t w_index = 0;
  std::uint16_t w_length = 0;

  static constexpr SetupPacket parse(const std::uint8_t* b) {
    return SetupPacket{b[0], b[1], static_cast<std::uint16_t>(b[2] | (b[3] << 8)),
                       static_cast<std::uint16_t>(b[4] | (b[5] << 8)),
                       static_cast<std::uint16_t>(b[6] | (b[7] << 8))};
  }
  [[nodiscard]] constexpr bool deviceToHost() const { return (bm_request_type & 0x80u) != 0; }
  [[nodiscard]] constexpr std::uint8_t type() const { return (bm_request_type >> 5) & 0x03u; }
  [[nodiscard]] constexpr std::uint8_t recipient() const { return bm_request_type & 0x1Fu; }
};

namespace request_type {
constexpr std::uint8_t kStandard = 0;
constexpr std::uint8_t kClass = 1;
constexpr std::uint8_t kVendor = 2;
}  // namespace request_type

namespace recipient {
constexpr std::uint8_t kDevice = 0;
constexpr std::uint8_t kInterface = 1;
constexpr std::uint8_t kEndpoint = 2;
}  // namespace recipient

namespace std_request {
constexpr std::uint8_t kGetStatus = 0;
constexpr std::uint8_t kClearFeature = 1;
constexpr std::uint8_t kSetFeature = 3;
constexpr std::uint8_t kSetAddress = 5;
constexpr std::uint8_t kGetDescriptor = 6;
constexpr std::uint8_t kSetDescriptor = 7;
constexpr std::uint8_t kGetConfiguration = 8;
constexpr std::uint8_t kSetConfiguration = 9;
constexpr std::uint8_t kGetInterface = 10;
constexpr std::uint8_t kSetInterface = 11;
constexpr std::uint8_t kSynchFrame = 12;
}  // namespace std_request

namespace feature {
constexpr std::uint16_t kEndpointHalt = 0;
constexpr std::uint16_t kDeviceRemoteWakeup = 1;
constexpr std::uint16_t kTestMode = 2;
}  // namespace feature

namespace descriptor_type {
constexpr std::uint8_t kDevice = 1;
constexpr std::uint8_t kConfiguration = 2;
constexpr std::uint8_t kString = 3;
constexpr std::uint8_t kInterface = 4;
constexpr std::uint8_t kEndpoint = 5;
constexpr std::uint8_t kDeviceQualifier = 6;
constexpr std::uint8_t kDfuFunctional = 0x21;
}  // namespace descriptor_type

/// DFU 1.1 class requests (interface recipient) and states.
namespace dfu {
constexpr std::uint8_t kDetach = 0;
constexpr std::uint8_t kDnload = 1;
constexpr std::uint8_t kUpload = 2;
constexpr std::uint8_t kGetStatus = 3;
constexpr std::uint8_t kClrStatus = 4;
constexpr std::uint8_t kGetState = 5;
constexpr std::uint8_t kAbort = 6;

constexpr std::uint8_t kStateAppIdle = 0;
constexpr std::uint8_t kStateAppDetach = 1;
constexpr std::uint8_t kStatusOk = 0;

constexpr std::uint8_t kAttrCanDnload = 1u << 0;
constexpr std::uint8_t kAttrCanUpload = 1u << 1;
constexpr std::uint8_t kAttrManifestationTolerant = 1u << 2;
constexpr std::uint8_t kAttrWillDetach = 1u << 3;
}  // namespace dfu

}  // namespace selftouch::fw::usb
