// Watchdog and bootloader entry.
//
// Contexts: MAIN LOOP only.
//  - Watchdog::kick() is called once per poll(); the independent watchdog resets the MCU when the
//    main loop stalls longer than its timeout (configured by the board, ~50 ms).
//  - Bootloader::enter() is called after the acknowledgement of an "enter bootloader" command has
//    been handed to the link. On the STM32 it arranges the jump to the system DFU bootloader and
//    resets (does not return); in firmware/sim it records the request and returns.
#pragma once

namespace selftouch::hal {

class Watchdog {
 public:
  virtual void kick() = 0;

 protected:
  ~Watchdog() = default;
};

class Bootloader {
 public:
  virtual void enter() = 0;

 protected:
  ~Bootloader() = default;
};

}  // namespace selftouch::hal
