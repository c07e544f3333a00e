// sim:// — placeholder until the firmware simulator target exists (replaced below).
#include "selftouch/host/error.hpp"
#include "selftouch/transport/transport.hpp"

namespace selftouch::host {

std::unique_ptr<Transport> makeSimTransport(const std::string& uri) {
  throw DeviceError("'" + uri + "': this build has no firmware simulator (firmware/sim)");
}

}  // namespace selftouch::host
