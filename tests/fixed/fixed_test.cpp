// Fixed-point Q formats vs double arithmetic: exhaustive for 8-bit formats (all pairs), exhaustive
// in one operand × edge + random values in the other for 16-bit formats, and edge values + dense
// random pairs for 32-bit formats (checked against an exact I128 reference and against double
// within half an LSB).
#include "selftouch/fixed/fixed.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace selftouch::fixed {
namespace {

__extension__ using I128 = __int128;  // exact reference arithmetic (GCC/Clang)

/// The contract in double: round half up (floor(x + 0.5)), then clamp to the raw range.
template <typename Q>
double expectedRaw(double real) {
  const double scaled = std::floor(real * std::ldexp(1.0, Q::kFractionBits) + 0.5);
  const double lo = static_cast<double>(std::numeric_limits<typename Q::Raw>::min());
  const double hi = static_cast<double>(std::numeric_limits<typename Q::Raw>::max());
  return std::min(std::max(scaled, lo), hi);
}

template <typename Q>
std::vector<typename Q::Raw> edgeValues() {
  using Raw = typename Q::Raw;
  using L = std::numeric_limits<Raw>;
  std::vector<Raw> v{
      L::min(), static_cast<Raw>(L::min() + 1), static_cast<Raw>(-1), 0, 1, static_cast<Raw>(L::max() - 1),
      L::max()};
  for (int s = 0; s < Q::kTotalBits - 1; ++s) {
    const auto p = static_cast<std::int64_t>(1) << s;
    for (std::int64_t d : {-1, 0, 1}) {
      for (std::int64_t sign : {1, -1}) {
        const std::int64_t x = sign * p + d;
        if (x >= L::min() && x <= L::max()) v.push_back(static_cast<Raw>(x));
      }
    }
  }
  return v;
}

template <typename Q>
bool same(const char* op, typename Q::Raw ra, typename Q::Raw rb, typename Q::Raw got, double expected) {
  if (static_cast<double>(got) == expected) return true;
  ADD_FAILURE() << "raw " << +ra << " " << op << " raw " << +rb << ": got raw " << +got << ", expected "
                << expected;
  return false;
}

// Plain comparisons in the hot loop (a gtest macro per operation would dominate the run time).
template <typename Q>
void checkPair(typename Q::Raw ra, typename Q::Raw rb) {
  const Q a = Q::fromRaw(ra);
  const Q b = Q::fromRaw(rb);
  const double da = a.toDouble();
  const double db = b.toDouble();
  bool ok = same<Q>("+", ra, rb, (a + b).raw(), expectedRaw<Q>(da + db));
  ok = ok && same<Q>("-", ra, rb, (a - b).raw(), expectedRaw<Q>(da - db));
  ok = ok && same<Q>("*", ra, rb, (a * b).raw(), expectedRaw<Q>(da * db));
  if (rb != 0) {
    ok = ok && same<Q>("/", ra, rb, (a / b).raw(), expectedRaw<Q>(da / db));
  } else {
    ok = ok && same<Q>("/", ra, rb, (a / b).raw(), ra < 0 ? Q::min().raw() : Q::max().raw());
  }
}

template <typename Q>
void checkUnary(typename Q::Raw r) {
  const Q a = Q::fromRaw(r);
  const double d = a.toDouble();
  ASSERT_EQ(d, static_cast<double>(r) * std::ldexp(1.0, -Q::kFractionBits));
  ASSERT_EQ(Q::fromDouble(d), a);
  ASSERT_EQ(static_cast<double>((-a).raw()), expectedRaw<Q>(-d));
  ASSERT_EQ(static_cast<double>(a.roundToInt()), std::floor(d + 0.5));
  // Conversions of values between representable ones round to nearest, ties up.
  const double lsb = std::ldexp(1.0, -Q::kFractionBits);
  ASSERT_EQ(static_cast<double>(Q::fromDouble(d + 0.25 * lsb).raw()), expectedRaw<Q>(d + 0.25 * lsb));
  ASSERT_EQ(static_cast<double>(Q::fromDouble(d + 0.5 * lsb).raw()), expectedRaw<Q>(d + 0.5 * lsb));
  ASSERT_EQ(static_cast<double>(Q::fromDouble(d - 0.75 * lsb).raw()), expectedRaw<Q>(d - 0.75 * lsb));
}

template <typename Q>
void exhaustive8() {
  for (int a = -128; a < 128; ++a) {
    checkUnary<Q>(static_cast<typename Q::Raw>(a));
    for (int b = -128; b < 128; ++b)
      checkPair<Q>(static_cast<typename Q::Raw>(a), static_cast<typename Q::Raw>(b));
  }
}

template <typename Q>
void exhaustive16() {
  std::mt19937 rng(1234);
  // The extremes, ±1, ±2^k for a few k and random values (all 2^32 pairs would take minutes).
  std::vector<typename Q::Raw> others{-32768, -32767, -16384, -4097, -256, -255, -128,  -2,    -1,   0,
                                      1,      2,      127,    128,   256,  4096, 16384, 32766, 32767};
  std::uniform_int_distribution<int> dist(-32768, 32767);
  while (others.size() < 40) others.push_back(static_cast<typename Q::Raw>(dist(rng)));
  for (int a = -32768; a < 32768; ++a) {
    const auto ra = static_cast<typename Q::Raw>(a);
    checkUnary<Q>(ra);
    for (auto rb : others) {
      checkPair<Q>(ra, rb);
      checkPair<Q>(rb, ra);
    }
    if (testing::Test::HasFailure()) return;
  }
}

TEST(Fixed, Q3_4Exhaustive) { exhaustive8<Fixed<3, 4>>(); }
TEST(Fixed, Q0_7Exhaustive) { exhaustive8<Fixed<0, 7>>(); }
TEST(Fixed, Q7_0Exhaustive) { exhaustive8<Fixed<7, 0>>(); }
TEST(Fixed, Q7_8Exhaustive) { exhaustive16<Q7_8>(); }
TEST(Fixed, Q0_15Exhaustive) { exhaustive16<Q0_15>(); }
TEST(Fixed, Q11_4Exhaustive) { exhaustive16<Fixed<11, 4>>(); }

// 32-bit formats: an exact reference in __int128, plus double within half an LSB.
template <typename Q>
std::int64_t exactRound(I128 num, I128 den) {  // floor(num/den + 1/2), den > 0
  I128 n2 = 2 * num + den;
  I128 d2 = 2 * den;
  I128 q = n2 / d2;
  if ((n2 % d2 != 0) && (n2 < 0)) --q;
  const I128 lo = std::numeric_limits<std::int32_t>::min();
  const I128 hi = std::numeric_limits<std::int32_t>::max();
  return static_cast<std::int64_t>(q < lo ? lo : (q > hi ? hi : q));
}

template <typename Q>
void check32(std::int32_t ra, std::int32_t rb) {
  const Q a = Q::fromRaw(ra);
  const Q b = Q::fromRaw(rb);
  const I128 one = static_cast<I128>(1) << Q::kFractionBits;
  EXPECT_EQ((a + b).raw(), exactRound<Q>(static_cast<I128>(ra) + rb, 1)) << ra << "+" << rb;
  EXPECT_EQ((a - b).raw(), exactRound<Q>(static_cast<I128>(ra) - rb, 1)) << ra << "-" << rb;
  EXPECT_EQ((a * b).raw(), exactRound<Q>(static_cast<I128>(ra) * rb, one)) << ra << "*" << rb;
  const double lsb = std::ldexp(1.0, -Q::kFractionBits);
  const double hi = Q::max().toDouble();
  const double lo = Q::min().toDouble();
  const double prod = std::min(std::max(a.toDouble() * b.toDouble(), lo), hi);
  EXPECT_LE(std::abs((a * b).toDouble() - prod), 0.5 * lsb * (1 + 1e-9) + std::abs(prod) * 1e-15);
  if (rb != 0) {
    I128 num = static_cast<I128>(ra) * one;
    I128 den = rb;
    if (den < 0) {
      num = -num;
      den = -den;
    }
    EXPECT_EQ((a / b).raw(), exactRound<Q>(num, den)) << ra << "/" << rb;
    const double quot = std::min(std::max(a.toDouble() / b.toDouble(), lo), hi);
    EXPECT_LE(std::abs((a / b).toDouble() - quot), 0.5 * lsb * (1 + 1e-9) + std::abs(quot) * 1e-15);
  }
  EXPECT_EQ(Q::fromDouble(a.toDouble()), a);
}

template <typename Q>
void dense32() {
  const auto edges = edgeValues<Q>();
  for (auto a : edges)
    for (auto b : edges) check32<Q>(a, b);
  std::mt19937_64 rng(99);
  std::uniform_int_distribution<std::int32_t> full(std::numeric_limits<std::int32_t>::min(),
                                                   std::numeric_limits<std::int32_t>::max());
  std::uniform_int_distribution<int> bits(0, 31);
  for (int i = 0; i < 300000; ++i) {
    // Mix full-range values with values of random magnitude so that small operands are covered.
    std::int32_t a = full(rng);
    std::int32_t b = full(rng);
    if (i % 2) a >>= bits(rng);
    if (i % 3) b >>= bits(rng);
    check32<Q>(a, b);
    if (testing::Test::HasFailure()) return;
  }
}

TEST(Fixed, Q15_16Dense) { dense32<Q15_16>(); }
TEST(Fixed, Q1_30Dense) { dense32<Q1_30>(); }
TEST(Fixed, Q31_0Dense) { dense32<Fixed<31, 0>>(); }
TEST(Fixed, Q0_31Dense) { dense32<Fixed<0, 31>>(); }

TEST(Fixed, FromDoubleSaturatesAndHandlesNaN) {
  EXPECT_EQ(Q7_8::fromDouble(1e9), Q7_8::max());
  EXPECT_EQ(Q7_8::fromDouble(-1e9), Q7_8::min());
  EXPECT_EQ(Q7_8::fromDouble(std::numeric_limits<double>::infinity()), Q7_8::max());
  EXPECT_EQ(Q7_8::fromDouble(std::nan("")), Q7_8{});
  EXPECT_EQ(Q15_16::fromDouble(-1.5).raw(), -98304);
  EXPECT_EQ(Q15_16::fromDouble(-1.5 / 65536.0).raw(), -1);  // tie: towards +inf
  EXPECT_EQ(Q15_16::fromInt(40000).raw(), Q15_16::max().raw());
  EXPECT_EQ(Q15_16::fromInt(-32768).raw(), std::numeric_limits<std::int32_t>::min());
}

TEST(Fixed, CastBetweenFormats) {
  for (int r = -32768; r < 32768; ++r) {
    const Q7_8 a = Q7_8::fromRaw(static_cast<std::int16_t>(r));
    const auto wide = fixedCast<Q15_16>(a);
    EXPECT_EQ(wide.toDouble(), a.toDouble());
    EXPECT_EQ(fixedCast<Q7_8>(wide), a);
    const auto narrow = fixedCast<Fixed<3, 4>>(a);
    using Q3_4 = Fixed<3, 4>;
    EXPECT_EQ(static_cast<double>(narrow.raw()), expectedRaw<Q3_4>(a.toDouble()));
    if (HasFailure()) return;
  }
}

TEST(Fixed, IntegerRoundingDivision) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<std::int32_t> dist(-5000000, 5000000);
  for (int i = 0; i < 200000; ++i) {
    const std::int32_t n = dist(rng);
    std::int32_t d = dist(rng) >> (i % 20);
    if (d == 0) d = 1;
    const double exact = static_cast<double>(n) / static_cast<double>(d);
    const double expected = exact < 0 ? -std::floor(-exact + 0.5) : std::floor(exact + 0.5);  // ties away
    ASSERT_EQ(static_cast<double>(divRoundNearest(n, d)), expected) << n << "/" << d;
    if (n >= 0 && d > 0) {
      ASSERT_EQ(static_cast<double>(
                    divRoundNearestUnsigned(static_cast<std::uint32_t>(n), static_cast<std::uint32_t>(d))),
                std::floor(exact + 0.5));
    }
  }
  EXPECT_EQ(divRoundNearest(std::numeric_limits<std::int32_t>::min(), -1),
            std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(divRoundNearest(std::numeric_limits<std::int32_t>::min(), 1),
            std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(divRoundNearest(5, 0), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(divRoundNearest(-5, 0), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(divRoundNearest(-3, 2), -2);
  EXPECT_EQ(divRoundNearest(3, -2), -2);
  EXPECT_EQ(divRoundNearestUnsigned(std::uint32_t{5}, std::uint32_t{2}), 3u);
  EXPECT_EQ(addSat(std::numeric_limits<std::int32_t>::max(), 1), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(subSat(std::numeric_limits<std::int32_t>::min(), 1), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(addSat(-5, 3), -2);
}

}  // namespace
}  // namespace selftouch::fixed
