// Fixed-point Q formats and rounding integer arithmetic (freestanding: no heap, no exceptions).
//
// `Fixed<kIntBits, kFracBits>` is the signed Q format Qm.n with m = kIntBits integer bits, n =
// kFracBits fraction bits and one sign bit, stored in an 8-, 16- or 32-bit two's complement integer
// (m + n + 1 ∈ {8, 16, 32}). Real value = raw · 2^−n; range [−2^m, 2^m − 2^−n].
//
// Every arithmetic operation is SATURATING (the result is clamped to the representable range,
// never wraps) and ROUNDS TO NEAREST with ties towards +∞ (round-half-up), which is what an
// arithmetic shift of `x + 2^(n−1)` gives and is cheap on a Cortex-M4. Division by zero saturates
// to max() for a non-negative dividend and min() for a negative one (documented behaviour, not a
// trap: the firmware never stops on arithmetic).
//
// The conversions to/from double are host-side helpers (tests, tools, configuration); the MCU
// per-frame path uses only integer operations. All functions are constexpr and real-time safe.
#pragma once

#include <cstdint>
#include <limits>
#include <type_traits>

namespace selftouch::fixed {

namespace detail {
template <int kBits>
struct Storage;
template <>
struct Storage<8> {
  using Raw = std::int8_t;
  using Wide = std::int32_t;
};
template <>
struct Storage<16> {
  using Raw = std::int16_t;
  using Wide = std::int32_t;
};
template <>
struct Storage<32> {
  using Raw = std::int32_t;
  using Wide = std::int64_t;
};

template <typename Raw, typename Wide>
constexpr Raw saturate(Wide v) {
  constexpr Wide kMax = std::numeric_limits<Raw>::max();
  constexpr Wide kMin = std::numeric_limits<Raw>::min();
  return static_cast<Raw>(v > kMax ? kMax : (v < kMin ? kMin : v));
}
}  // namespace detail

// ---------------------------------------------------------------------------------------------
// Rounding integer division (used by the feature kernel and by Fixed::operator/).

/// round(n / d) for d > 0, ties towards +∞. Precondition: n + d/2 does not overflow.
constexpr std::uint32_t divRoundNearestUnsigned(std::uint32_t n, std::uint32_t d) { return (n + d / 2u) / d; }

/// round(n / d), ties away from zero, for any sign of n and d ≠ 0. Exact for the whole int32
/// range except n = INT32_MIN, d = −1, which saturates to INT32_MAX. d == 0 saturates by sign of n.
constexpr std::int32_t divRoundNearest(std::int32_t n, std::int32_t d) {
  if (d == 0)
    return n < 0 ? std::numeric_limits<std::int32_t>::min() : std::numeric_limits<std::int32_t>::max();
  const bool negative = (n < 0) != (d < 0);
  const std::uint32_t un = n < 0 ? 0u - static_cast<std::uint32_t>(n) : static_cast<std::uint32_t>(n);
  const std::uint32_t ud = d < 0 ? 0u - static_cast<std::uint32_t>(d) : static_cast<std::uint32_t>(d);
  // q·ud + r = un; round half away from zero: add one when 2r ≥ ud (no overflow: r < ud ≤ 2^31).
  std::uint32_t q = un / ud;
  const std::uint32_t r = un % ud;
  if (r >= ud - r) ++q;
  if (negative)
    return q >= 0x80000000u ? std::numeric_limits<std::int32_t>::min() : -static_cast<std::int32_t>(q);
  return q > 0x7fffffffu ? std::numeric_limits<std::int32_t>::max() : static_cast<std::int32_t>(q);
}

/// Saturating int32 add / subtract.
constexpr std::int32_t addSat(std::int32_t a, std::int32_t b) {
  return detail::saturate<std::int32_t>(static_cast<std::int64_t>(a) + b);
}
constexpr std::int32_t subSat(std::int32_t a, std::int32_t b) {
  return detail::saturate<std::int32_t>(static_cast<std::int64_t>(a) - b);
}

// ---------------------------------------------------------------------------------------------

template <int kIntBits, int kFracBits>
class Fixed {
 public:
  static constexpr int kIntegerBits = kIntBits;
  static constexpr int kFractionBits = kFracBits;
  static constexpr int kTotalBits = kIntBits + kFracBits + 1;
  static_assert(kIntBits >= 0 && kFracBits >= 0, "Q format bit counts must be non-negative");
  static_assert(kTotalBits == 8 || kTotalBits == 16 || kTotalBits == 32,
                "Q format must fill an 8-, 16- or 32-bit signed integer (m + n + 1 bits)");
  using Raw = typename detail::Storage<kTotalBits>::Raw;
  using Wide = typename detail::Storage<kTotalBits>::Wide;

  constexpr Fixed() = default;
  static constexpr Fixed fromRaw(Raw raw) {
    Fixed f;
    f.raw_ = raw;
    return f;
  }
  /// Integer value, saturating.
  static constexpr Fixed fromInt(std::int32_t v) {
    return fromRaw(detail::saturate<Raw>(static_cast<std::int64_t>(v) * (std::int64_t{1} << kFracBits)));
  }
  /// Nearest representable value (ties towards +∞), saturating; NaN maps to 0. Host-side helper.
  static constexpr Fixed fromDouble(double v) {
    if (!(v == v)) return Fixed{};
    const double scaled = v * static_cast<double>(std::int64_t{1} << kFracBits);
    if (scaled >= static_cast<double>(std::numeric_limits<Raw>::max())) return max();
    if (scaled <= static_cast<double>(std::numeric_limits<Raw>::min())) return min();
    // floor(scaled + 0.5) without <cmath> (constexpr): truncate, then fix negative non-integers.
    const double shifted = scaled + 0.5;
    auto t = static_cast<std::int64_t>(shifted);
    if (static_cast<double>(t) > shifted) --t;
    return fromRaw(detail::saturate<Raw>(t));
  }
  static constexpr Fixed max() { return fromRaw(std::numeric_limits<Raw>::max()); }
  static constexpr Fixed min() { return fromRaw(std::numeric_limits<Raw>::min()); }
  /// One unit in the last place, 2^−n.
  static constexpr Fixed epsilon() { return fromRaw(1); }

  [[nodiscard]] constexpr Raw raw() const { return raw_; }
  [[nodiscard]] constexpr double toDouble() const {
    return static_cast<double>(raw_) / static_cast<double>(std::int64_t{1} << kFracBits);
  }
  [[nodiscard]] constexpr float toFloat() const {
    return static_cast<float>(raw_) / static_cast<float>(std::int64_t{1} << kFracBits);
  }
  /// Nearest integer (ties towards +∞).
  [[nodiscard]] constexpr std::int32_t roundToInt() const {
    if constexpr (kFracBits == 0) {
      return raw_;
    } else {
      return static_cast<std::int32_t>(
          (static_cast<std::int64_t>(raw_) + (std::int64_t{1} << (kFracBits - 1))) >> kFracBits);
    }
  }

  friend constexpr Fixed operator+(Fixed a, Fixed b) {
    return fromRaw(detail::saturate<Raw>(static_cast<Wide>(a.raw_) + static_cast<Wide>(b.raw_)));
  }
  friend constexpr Fixed operator-(Fixed a, Fixed b) {
    return fromRaw(detail::saturate<Raw>(static_cast<Wide>(a.raw_) - static_cast<Wide>(b.raw_)));
  }
  constexpr Fixed operator-() const { return fromRaw(detail::saturate<Raw>(-static_cast<Wide>(raw_))); }
  /// Product rounded to nearest (ties towards +∞), saturating.
  friend constexpr Fixed operator*(Fixed a, Fixed b) {
    const Wide p = static_cast<Wide>(a.raw_) * static_cast<Wide>(b.raw_);
    if constexpr (kFracBits == 0) {
      return fromRaw(detail::saturate<Raw>(p));
    } else {
      // p + 2^(n−1) cannot overflow Wide: |p| ≤ 2^(2·total−2).
      return fromRaw(detail::saturate<Raw>((p + (Wide{1} << (kFracBits - 1))) >> kFracBits));
    }
  }
  /// Quotient rounded to nearest (ties towards +∞), saturating; b == 0 saturates by sign of a.
  /// Exact for every format (magnitudes in uint64: |a·2^n| ≤ 2^62 + ..., no 128-bit arithmetic,
  /// which arm-none-eabi does not have).
  friend constexpr Fixed operator/(Fixed a, Fixed b) {
    if (b.raw_ == 0) return a.raw_ < 0 ? min() : max();
    const std::int64_t num = static_cast<std::int64_t>(a.raw_) * (std::int64_t{1} << kFracBits);
    const std::int64_t den = b.raw_;
    const bool negative = (num < 0) != (den < 0);
    const std::uint64_t un = num < 0 ? 0u - static_cast<std::uint64_t>(num) : static_cast<std::uint64_t>(num);
    const std::uint64_t ud = den < 0 ? 0u - static_cast<std::uint64_t>(den) : static_cast<std::uint64_t>(den);
    const std::uint64_t q = un / ud;
    const std::uint64_t r = un % ud;
    constexpr std::uint64_t kMaxMagnitude = static_cast<std::uint64_t>(std::numeric_limits<Raw>::max());
    if (!negative) {
      // floor(x + 1/2) = q + (2r ≥ ud)
      const std::uint64_t m = q + (r >= ud - r ? 1u : 0u);
      return m > kMaxMagnitude ? max() : fromRaw(static_cast<Raw>(m));
    }
    // floor(−x + 1/2) = −(q + (2r > ud))
    const std::uint64_t m = q + (r > ud - r ? 1u : 0u);
    return m > kMaxMagnitude + 1u ? min() : fromRaw(static_cast<Raw>(-static_cast<std::int64_t>(m)));
  }
  constexpr Fixed& operator+=(Fixed b) { return *this = *this + b; }
  constexpr Fixed& operator-=(Fixed b) { return *this = *this - b; }
  constexpr Fixed& operator*=(Fixed b) { return *this = *this * b; }
  constexpr Fixed& operator/=(Fixed b) { return *this = *this / b; }

  friend constexpr bool operator==(Fixed a, Fixed b) { return a.raw_ == b.raw_; }
  friend constexpr auto operator<=>(Fixed a, Fixed b) { return a.raw_ <=> b.raw_; }

 private:
  Raw raw_ = 0;
};

/// Common formats.
using Q7_8 = Fixed<7, 8>;      // 16-bit, ±128, 1/256 resolution
using Q0_15 = Fixed<0, 15>;    // 16-bit, [−1, 1)
using Q15_16 = Fixed<15, 16>;  // 32-bit, ±32768, 1/65536 resolution
using Q1_30 = Fixed<1, 30>;    // 32-bit, [−2, 2)

/// Converts between Q formats, rounding to nearest (ties towards +∞) and saturating.
template <typename To, typename From>
constexpr To fixedCast(From v) {
  constexpr int kShift = To::kFractionBits - From::kFractionBits;
  const std::int64_t raw = v.raw();
  if constexpr (kShift >= 0) {
    return To::fromRaw(detail::saturate<typename To::Raw>(raw * (std::int64_t{1} << kShift)));
  } else {
    return To::fromRaw(
        detail::saturate<typename To::Raw>((raw + (std::int64_t{1} << (-kShift - 1))) >> (-kShift)));
  }
}

static_assert(Q7_8::fromInt(3).raw() == 768);
static_assert((Q7_8::fromInt(100) + Q7_8::fromInt(100)) == Q7_8::max());
static_assert((Q7_8::fromDouble(-0.5) * Q7_8::fromDouble(0.5)).toDouble() == -0.25);
static_assert(divRoundNearest(-7, 2) == -4 && divRoundNearest(7, 2) == 4 && divRoundNearest(5, 3) == 2);

}  // namespace selftouch::fixed
