// Fixed-capacity, NUL-terminated text for freestanding code (firmware benchmark metrics over
// semihosting, the golden output of the QEMU tests): no heap, no formatting library, no locale.
// Appending past the capacity truncates; the text always stays terminated. constexpr, any context.
#pragma once

#include <cstddef>
#include <cstdint>

namespace selftouch {

/// N bytes of storage: at most N − 1 characters.
template <std::size_t N>
class FixedText {
  static_assert(N >= 2, "room for one character and the terminator");

 public:
  constexpr FixedText& text(const char* s) {
    while (*s != '\0') put(*s++);
    return *this;
  }
  /// Decimal, '-' for negative values (INT64_MIN included).
  constexpr FixedText& integer(std::int64_t v) {
    char digits[20] = {};
    int n = 0;
    std::uint64_t u = v < 0 ? 0u - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
    do {
      digits[n++] = static_cast<char>('0' + u % 10u);
      u /= 10u;
    } while (u != 0);
    if (v < 0) put('-');
    while (n > 0) put(digits[--n]);
    return *this;
  }
  /// "0x" and eight lower-case hex digits.
  constexpr FixedText& hex32(std::uint32_t v) {
    put('0');
    put('x');
    for (int shift = 28; shift >= 0; shift -= 4) put("0123456789abcdef"[(v >> shift) & 0xfu]);
    return *this;
  }
  constexpr void clear() {
    size_ = 0;
    buffer_[0] = '\0';
  }
  [[nodiscard]] constexpr const char* c_str() const { return buffer_; }
  [[nodiscard]] constexpr std::size_t size() const { return size_; }
  [[nodiscard]] static constexpr std::size_t capacity() { return N - 1; }

 private:
  constexpr void put(char c) {
    if (size_ + 1 < N) {
      buffer_[size_++] = c;
      buffer_[size_] = '\0';
    }
  }

  char buffer_[N] = {};
  std::size_t size_ = 0;
};

}  // namespace selftouch
