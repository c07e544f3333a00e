// ARM semihosting (the debugger/QEMU host services), for test images under QEMU only.
//
// A semihosting call is `bkpt 0xAB`: without a debugger or `-semihosting-config enable=on` it
// faults (QEMU: locks the CPU), so production firmware never calls these. The QEMU images use them
// to print lines and to turn main's return value into QEMU's exit code.
#pragma once

#include <cstdint>

namespace selftouch::board::semihosting {

/// Writes a NUL-terminated string to the host's stdout (SYS_WRITE0).
void write0(const char* text);

/// Ends the program: QEMU exits with `code` (SYS_EXIT_EXTENDED, ADP_Stopped_ApplicationExit).
[[noreturn]] void exit(int code);

}  // namespace selftouch::board::semihosting
