// Conversions between the wire codec's CAN frame and the HAL's mailbox frame. The two types have the
// same fields on purpose (the HAL must not depend on the codecs' types); these are the one place
// that copies between them. Freestanding, constexpr, any context.
#pragma once

#include "selftouch/hal/can_link.hpp"
#include "selftouch/wire/can_messages.hpp"

namespace selftouch::fw {

constexpr hal::CanFrame toHal(const wire::CanFrame& f) {
  hal::CanFrame h;
  h.id = f.id;
  h.extended = f.extended;
  h.remote = f.remote;
  h.dlc = f.dlc;
  h.data = f.data;
  return h;
}

constexpr wire::CanFrame toWire(const hal::CanFrame& h) {
  wire::CanFrame f;
  f.id = h.id;
  f.extended = h.extended;
  f.remote = h.remote;
  f.dlc = h.dlc;
  f.data = h.data;
  return f;
}

}  // namespace selftouch::fw
