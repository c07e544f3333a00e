// ARM semihosting calls (see semihosting.hpp). Thumb: `bkpt 0xAB`, operation in r0, argument in r1.
#include "selftouch/board/semihosting.hpp"

namespace selftouch::board::semihosting {
namespace {

constexpr std::uint32_t kSysWrite0 = 0x04;
constexpr std::uint32_t kSysExit = 0x18;
constexpr std::uint32_t kSysExitExtended = 0x20;
constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;

std::uint32_t call(std::uint32_t op, const void* arg) {
  std::uint32_t result;
  asm volatile(
      "mov r0, %[op]\n"
      "mov r1, %[arg]\n"
      "bkpt 0xab\n"
      "mov %[result], r0\n"
      : [result] "=r"(result)
      : [op] "r"(op), [arg] "r"(arg)
      : "r0", "r1", "memory");
  return result;
}

}  // namespace

void write0(const char* text) { (void)call(kSysWrite0, text); }

void exit(int code) {
  // SYS_EXIT_EXTENDED carries the exit status on 32-bit ARM (QEMU turns it into its exit code);
  // plain SYS_EXIT only distinguishes "application exit" (0) from anything else (1), which is
  // the fallback if a host does not implement the extended call.
  const std::uint32_t block[2] = {kAdpStoppedApplicationExit, static_cast<std::uint32_t>(code)};
  (void)call(kSysExitExtended, block);
  (void)call(kSysExit, reinterpret_cast<const void*>(code == 0 ? kAdpStoppedApplicationExit : 0x20024u));
  for (;;) {
  }
}

}  // namespace selftouch::board::semihosting
