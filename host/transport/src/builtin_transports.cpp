// The schemes host_transport provides. The CAN transport adds its line here.
#include "selftouch/transport/transport.hpp"

namespace selftouch::host {

void registerBuiltinTransports(TransportRegistry& registry) { (void)registry; }

}  // namespace selftouch::host
