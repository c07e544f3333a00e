// The schemes host_transport provides. The CAN transport adds its line here.
#include "selftouch/transport/transport.hpp"
#include "selftouch/transport/usb_transport.hpp"

namespace selftouch::host {

void registerBuiltinTransports(TransportRegistry& registry) {
  registry.add("usb", "VID:PID[/SERIAL]  a selftouch sensor over USB (libusb), default usb://1209:0007",
               &makeUsbTransport);
}

}  // namespace selftouch::host
