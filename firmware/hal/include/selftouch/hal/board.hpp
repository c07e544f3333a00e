// Everything the firmware core needs from a board, as references (the board owns the objects,
// statically). fw::Device takes one of these at construction.
#pragma once

#include "selftouch/hal/can_link.hpp"
#include "selftouch/hal/clock.hpp"
#include "selftouch/hal/scan.hpp"
#include "selftouch/hal/settings_store.hpp"
#include "selftouch/hal/system.hpp"
#include "selftouch/hal/usb_link.hpp"

namespace selftouch::hal {

struct Board {
  ScanDriver& scan;
  Clock& clock;
  UsbLink& usb;
  CanLink& can;
  SettingsStore& settings;
  Watchdog& watchdog;
  Bootloader& bootloader;
};

}  // namespace selftouch::hal
