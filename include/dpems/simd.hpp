#pragma once
/// \file simd.hpp
/// A number type for model code that runs several grid points at a time, and table
/// interpolation that works on it (issue 12, item 2; the choice: docs/design.md, "SIMD for
/// model code: the choice").
///
/// A model's step written once as a function template over its number type `T` runs for
/// `T = double` (one point) and for `T = dpems::simd::batch<W>` (W points, W = 2, 4 or 8):
///
/// \code
/// namespace ds = dpems::simd;
/// template <class T>
/// DPEMS_SIMD_INLINE T current(const ds::UniformTable1D& ocv, const T& soc, const T& P) {
///   const T V = ocv.clamped(soc);                       // a table look-up (a gather)
///   const T R = ds::select(P > 0.0, T(0.10), T(0.12));  // a choice without a branch
///   const T disc = V * V - 4.0 * R * P;
///   return (V - ds::sqrt(ds::max(disc, T(0.0)))) / (2.0 * R);
/// }
/// \endcode
///
/// `batch` is a small wrapper over the GCC/clang vector extensions (`vector_size`), with
/// builtin operators only and no intrinsics, so its code carries no instruction set of its own:
/// inlined into a function with `[[gnu::target("avx512f,avx512dq")]]` (or `"avx2,fma"`) it is
/// compiled for that instruction set, in a build without any `-m` flag; elsewhere the compiler
/// lowers its vectors to what the target has (SSE2 at the x86-64 baseline; 128-bit NEON on
/// AArch64 by the compilers' documentation, not tested).
/// Its copy constructor is user-provided on purpose: that makes the type non-trivial for
/// calls, so it is passed by reference in every instruction set and a call that is not inlined
/// between code compiled for different instruction sets stays correct (with a trivially
/// copyable 32-byte vector struct, GCC 12 passes it in a `ymm` register from AVX2 code and
/// reads it from the stack in baseline code, silently). Speed needs inlining: every function
/// here is `always_inline`, and a model's own templates should be `DPEMS_SIMD_INLINE` too.
///
/// Lane by lane the results are those of the `double` instantiation (same formula, same
/// operations, same clamping), exactly when neither is contracted into fused multiply-adds:
/// at the x86-64 baseline, or with `-ffp-contract=off` (as tests/test_simd.cpp is built). In
/// an AVX2 or AVX-512 function both compilers contract by default (GCC: `-ffp-contract=fast`
/// in GNU mode; clang: within one source expression, so the scalar code but not the batch's
/// operator calls), and results then agree to rounding (within 3e-15 relative on the test's
/// model).
/// `sqrt` becomes one vector instruction only with `-fno-math-errno` (`dpems::fast`);
/// otherwise it is a square root per lane.
///
/// Needs GCC or clang (the vector extensions).

#if !defined(__GNUC__) && !defined(__clang__)
#error "dpems/simd.hpp needs GCC or clang (it is built on their vector extensions)"
#endif

#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "dpems/concepts.hpp"
#include "dpems/error.hpp"
#include "dpems/grid.hpp"

/// Forces inlining (GCC/clang `always_inline`): for a model's templates over the number type,
/// so that they are compiled for the instruction set of the kernel that calls them.
#define DPEMS_SIMD_INLINE inline __attribute__((always_inline))

namespace dpems::simd {

namespace detail {
/// The vector types of W lanes (explicit specialisations: GCC 12 ignores a `vector_size`
/// that depends on a template parameter).
template <std::size_t W>
struct vec;
/// 2 lanes (SSE2, NEON).
template <>
struct vec<2> {
  typedef double f __attribute__((vector_size(16)));        ///< the values
  typedef std::int64_t m __attribute__((vector_size(16)));  ///< masks: all bits set or clear
  typedef std::int32_t i __attribute__((vector_size(8)));   ///< table indices
};
/// 4 lanes (AVX2).
template <>
struct vec<4> {
  typedef double f __attribute__((vector_size(32)));        ///< the values
  typedef std::int64_t m __attribute__((vector_size(32)));  ///< masks: all bits set or clear
  typedef std::int32_t i __attribute__((vector_size(16)));  ///< table indices
};
/// 8 lanes (AVX-512).
template <>
struct vec<8> {
  typedef double f __attribute__((vector_size(64)));        ///< the values
  typedef std::int64_t m __attribute__((vector_size(64)));  ///< masks: all bits set or clear
  typedef std::int32_t i __attribute__((vector_size(32)));  ///< table indices
};
}  // namespace detail

template <std::size_t W>
class batch;

/// The result of comparing two batches: a true or false per lane.
///
/// `&` and `|` are the maximum and minimum of the lanes' bits (-1 true, 0 false), not bitwise:
/// a comparison made in a function compiled for the x86-64 baseline (where this header's
/// operators are) has a mask type of 64-bit lanes, and GCC 12 splits a bitwise `&` of two such
/// masks into one scalar compare per lane once it is inlined into an AVX-512 function (whose
/// masks are 1-bit); max/min stay vector instructions. (Nested selects with constant arms,
/// `select(a, select(b, 1.0, 0.0), 0.0)`, are folded into that `&` by the compiler itself and
/// split the same way: write `select(a && b, 1.0, 0.0)`.)
template <std::size_t W>
class mask {
 public:
  /// The lanes' bits (all set for true).
  using bits_type = typename detail::vec<W>::m;
  /// All lanes false.
  DPEMS_SIMD_INLINE mask() noexcept : m_{} {}
  /// Every lane `b`.
  DPEMS_SIMD_INLINE mask(bool b) noexcept : m_(bits_type{} - static_cast<std::int64_t>(b)) {}
  /// A copy (user-provided: see the file comment).
  DPEMS_SIMD_INLINE mask(const mask& o) noexcept : m_(o.m_) {}
  /// Assignment.
  DPEMS_SIMD_INLINE mask& operator=(const mask&) noexcept = default;
  /// Lane i.
  DPEMS_SIMD_INLINE bool operator[](std::size_t i) const noexcept { return m_[i] != 0; }
  /// The lanes' bits.
  DPEMS_SIMD_INLINE const bits_type& bits() const noexcept { return m_; }
  /// From the lanes' bits (each all set or all clear).
  static DPEMS_SIMD_INLINE mask from_bits(const bits_type& b) noexcept {
    mask r;
    r.m_ = b;
    return r;
  }
  /// Lane-wise and.
  friend DPEMS_SIMD_INLINE mask operator&(const mask& a, const mask& b) noexcept {
    return from_bits(a.m_ < b.m_ ? b.m_ : a.m_);  // max of -1 (true) and 0: see the class note
  }
  /// Lane-wise or.
  friend DPEMS_SIMD_INLINE mask operator|(const mask& a, const mask& b) noexcept {
    return from_bits(a.m_ < b.m_ ? a.m_ : b.m_);  // min of -1 (true) and 0
  }
  /// Lane-wise exclusive or.
  friend DPEMS_SIMD_INLINE mask operator^(const mask& a, const mask& b) noexcept {
    return from_bits(a.m_ ^ b.m_);
  }
  /// Lane-wise not.
  friend DPEMS_SIMD_INLINE mask operator!(const mask& a) noexcept { return from_bits(~a.m_); }
  /// Lane-wise and, written as for `bool` (both sides are evaluated): so that
  /// `(a > 0.0) && (b < 1.0)` is a `bool` for doubles and a mask for batches (with `&` two
  /// bools give an `int`, which a braced initialiser of `feasible` refuses as narrowing).
  friend DPEMS_SIMD_INLINE mask operator&&(const mask& a, const mask& b) noexcept { return a & b; }
  /// Lane-wise or, written as for `bool` (both sides are evaluated).
  friend DPEMS_SIMD_INLINE mask operator||(const mask& a, const mask& b) noexcept { return a | b; }

 private:
  bits_type m_;
};

/// W doubles computed together (W = 2, 4 or 8): the number type of a model's step for W grid
/// points. Arithmetic and comparisons are lane by lane, with `double` operands broadcast.
template <std::size_t W>
class batch {
  static_assert(W == 2 || W == 4 || W == 8, "dpems::simd::batch: W is 2, 4 or 8");

 public:
  /// The number of lanes.
  static constexpr std::size_t size = W;
  /// The vector type holding the lanes.
  using vector_type = typename detail::vec<W>::f;
  /// The mask type of comparisons.
  using mask_type = mask<W>;

  /// All lanes zero.
  DPEMS_SIMD_INLINE batch() noexcept : v_{} {}
  /// Every lane x (implicit, so that `x * 2.0` and `T(0.5)` read as for `double`).
  DPEMS_SIMD_INLINE batch(double x) noexcept : v_(vector_type{} + x) {}
  /// A copy (user-provided: see the file comment).
  DPEMS_SIMD_INLINE batch(const batch& o) noexcept : v_(o.v_) {}
  /// Assignment.
  DPEMS_SIMD_INLINE batch& operator=(const batch&) noexcept = default;

  /// W doubles from `p` (any alignment).
  static DPEMS_SIMD_INLINE batch load(const double* p) noexcept {
    // lane by lane (the compiler makes one unaligned vector load of it), not memcpy: GCC 12
    // turns a 64-byte memcpy into a 512-bit integer load, which in a function compiled for the
    // x86-64 baseline and inlined into an AVX-512 one splits every later operation into lanes
    return [&]<std::size_t... L>(std::index_sequence<L...>) {
      return from_vector(vector_type{p[L]...});
    }
    (std::make_index_sequence<W>{});
  }
  /// From the vector of lanes.
  static DPEMS_SIMD_INLINE batch from_vector(const vector_type& v) noexcept {
    batch r;
    r.v_ = v;
    return r;
  }
  /// Writes the W lanes to `p` (any alignment).
  DPEMS_SIMD_INLINE void store(double* p) const noexcept {
    for (std::size_t i = 0; i < W; ++i) p[i] = v_[i];  // lane by lane, as load
  }
  /// Lane i.
  DPEMS_SIMD_INLINE double operator[](std::size_t i) const noexcept { return v_[i]; }
  /// Sets lane i to x.
  DPEMS_SIMD_INLINE void set(std::size_t i, double x) noexcept { v_[i] = x; }
  /// The vector of lanes.
  DPEMS_SIMD_INLINE const vector_type& vector() const noexcept { return v_; }

  /// Negation.
  friend DPEMS_SIMD_INLINE batch operator-(const batch& a) noexcept { return from_vector(-a.v_); }
  /// Sum.
  friend DPEMS_SIMD_INLINE batch operator+(const batch& a, const batch& b) noexcept {
    return from_vector(a.v_ + b.v_);
  }
  /// Difference.
  friend DPEMS_SIMD_INLINE batch operator-(const batch& a, const batch& b) noexcept {
    return from_vector(a.v_ - b.v_);
  }
  /// Product.
  friend DPEMS_SIMD_INLINE batch operator*(const batch& a, const batch& b) noexcept {
    return from_vector(a.v_ * b.v_);
  }
  /// Quotient.
  friend DPEMS_SIMD_INLINE batch operator/(const batch& a, const batch& b) noexcept {
    return from_vector(a.v_ / b.v_);
  }
  /// Adds b.
  DPEMS_SIMD_INLINE batch& operator+=(const batch& b) noexcept { return *this = *this + b; }
  /// Subtracts b.
  DPEMS_SIMD_INLINE batch& operator-=(const batch& b) noexcept { return *this = *this - b; }
  /// Multiplies by b.
  DPEMS_SIMD_INLINE batch& operator*=(const batch& b) noexcept { return *this = *this * b; }
  /// Divides by b.
  DPEMS_SIMD_INLINE batch& operator/=(const batch& b) noexcept { return *this = *this / b; }

  /// Lane-wise a < b (false where either is NaN, as for double).
  friend DPEMS_SIMD_INLINE mask_type operator<(const batch& a, const batch& b) noexcept {
    return mask_type::from_bits(a.v_ < b.v_);
  }
  /// Lane-wise a <= b.
  friend DPEMS_SIMD_INLINE mask_type operator<=(const batch& a, const batch& b) noexcept {
    return mask_type::from_bits(a.v_ <= b.v_);
  }
  /// Lane-wise a > b.
  friend DPEMS_SIMD_INLINE mask_type operator>(const batch& a, const batch& b) noexcept {
    return mask_type::from_bits(a.v_ > b.v_);
  }
  /// Lane-wise a >= b.
  friend DPEMS_SIMD_INLINE mask_type operator>=(const batch& a, const batch& b) noexcept {
    return mask_type::from_bits(a.v_ >= b.v_);
  }
  /// Lane-wise a == b.
  friend DPEMS_SIMD_INLINE mask_type operator==(const batch& a, const batch& b) noexcept {
    return mask_type::from_bits(a.v_ == b.v_);
  }
  /// Lane-wise a != b (true where either is NaN, as for double).
  friend DPEMS_SIMD_INLINE mask_type operator!=(const batch& a, const batch& b) noexcept {
    return mask_type::from_bits(a.v_ != b.v_);
  }

 private:
  vector_type v_;
};

/// `a` where `m` is true, `b` elsewhere, lane by lane.
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> select(const mask<W>& m, const batch<W>& a, const batch<W>& b) noexcept {
  return batch<W>::from_vector(m.bits() ? a.vector() : b.vector());
}
/// `a` where `m` is true, `b` elsewhere (b broadcast).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> select(const mask<W>& m, const batch<W>& a, double b) noexcept {
  return select(m, a, batch<W>(b));
}
/// `a` where `m` is true, `b` elsewhere (a broadcast).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> select(const mask<W>& m, double a, const batch<W>& b) noexcept {
  return select(m, batch<W>(a), b);
}
/// `a` where `m` is true, `b` elsewhere (both broadcast).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> select(const mask<W>& m, double a, double b) noexcept {
  return select(m, batch<W>(a), batch<W>(b));
}
/// Lane-wise `b < a ? b : a`, which is `std::min(a, b)` (NaN as there).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> min(const batch<W>& a, const batch<W>& b) noexcept {
  return batch<W>::from_vector(b.vector() < a.vector() ? b.vector() : a.vector());
}
/// `min` with b broadcast.
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> min(const batch<W>& a, double b) noexcept {
  return min(a, batch<W>(b));
}
/// `min` with a broadcast.
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> min(double a, const batch<W>& b) noexcept {
  return min(batch<W>(a), b);
}
/// Lane-wise `a < b ? b : a`, which is `std::max(a, b)` (NaN as there).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> max(const batch<W>& a, const batch<W>& b) noexcept {
  return batch<W>::from_vector(a.vector() < b.vector() ? b.vector() : a.vector());
}
/// `max` with b broadcast.
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> max(const batch<W>& a, double b) noexcept {
  return max(a, batch<W>(b));
}
/// `max` with a broadcast.
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> max(double a, const batch<W>& b) noexcept {
  return max(batch<W>(a), b);
}
/// Lane-wise absolute value (clears the sign bit, as `std::fabs`).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> abs(const batch<W>& a) noexcept {
  using F = typename detail::vec<W>::f;
  using M = typename detail::vec<W>::m;
  return batch<W>::from_vector((F)((M)a.vector() & (M{} + INT64_MAX)));
}

namespace detail {
/// f applied to each lane of a (lane by lane: the compiler may merge the calls into one
/// vector instruction).
template <std::size_t W, std::size_t... L, class F>
DPEMS_SIMD_INLINE batch<W> lanewise(const batch<W>& a, std::index_sequence<L...>, F f) noexcept {
  return batch<W>::from_vector(typename batch<W>::vector_type{f(a[L])...});
}
}  // namespace detail

/// Lane-wise square root: one vector instruction with -fno-math-errno (`dpems::fast`), a
/// square root (and errno check) per lane without.
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> sqrt(const batch<W>& a) noexcept {
  return detail::lanewise(a, std::make_index_sequence<W>{},
                          [](double x) { return __builtin_sqrt(x); });
}
/// Lane-wise floor (a rounding per lane unless the compiler merges them).
template <std::size_t W>
DPEMS_SIMD_INLINE batch<W> floor(const batch<W>& a) noexcept {
  return detail::lanewise(a, std::make_index_sequence<W>{},
                          [](double x) { return __builtin_floor(x); });
}

/// True when T is a `batch`.
template <class T>
inline constexpr bool is_batch_v = false;
/// True: `batch<W>` is a batch.
template <std::size_t W>
inline constexpr bool is_batch_v<batch<W>> = true;

/// The number of lanes of a number type: 1 for double, W for `batch<W>`.
template <class T>
inline constexpr std::size_t lanes_v = 1;
/// W lanes of `batch<W>`.
template <std::size_t W>
inline constexpr std::size_t lanes_v<batch<W>> = W;

/// `a` if `m`, else `b`: the scalar `select`, so that one template serves double and batch.
DPEMS_SIMD_INLINE double select(bool m, double a, double b) noexcept { return m ? a : b; }
/// `b < a ? b : a` (`std::min`).
DPEMS_SIMD_INLINE double min(double a, double b) noexcept { return b < a ? b : a; }
/// `a < b ? b : a` (`std::max`).
DPEMS_SIMD_INLINE double max(double a, double b) noexcept { return a < b ? b : a; }
/// `std::fabs`.
DPEMS_SIMD_INLINE double abs(double a) noexcept { return __builtin_fabs(a); }
/// `std::sqrt`.
DPEMS_SIMD_INLINE double sqrt(double a) noexcept { return __builtin_sqrt(a); }
/// `std::floor`.
DPEMS_SIMD_INLINE double floor(double a) noexcept { return __builtin_floor(a); }
/// `m` (the scalar of `any` over a mask).
DPEMS_SIMD_INLINE bool any(bool m) noexcept { return m; }
/// `m` (the scalar of `all` over a mask).
DPEMS_SIMD_INLINE bool all(bool m) noexcept { return m; }
/// True when some lane of `m` is true. (An OR of the lanes by shuffles: reducing them one by
/// one lets GCC 12 fold `any(a < b) || any(a > b)` into `a <> b` and then store that in place
/// of `a > b`, a wrong result seen in tests/test_simd.cpp.)
template <std::size_t W>
DPEMS_SIMD_INLINE bool any(const mask<W>& m) noexcept {
  typename mask<W>::bits_type b = m.bits();
  if constexpr (W == 8) {
    b |= __builtin_shufflevector(b, b, 4, 5, 6, 7, 0, 1, 2, 3);
    b |= __builtin_shufflevector(b, b, 2, 3, 0, 1, 6, 7, 4, 5);
    b |= __builtin_shufflevector(b, b, 1, 0, 3, 2, 5, 4, 7, 6);
  } else if constexpr (W == 4) {
    b |= __builtin_shufflevector(b, b, 2, 3, 0, 1);
    b |= __builtin_shufflevector(b, b, 1, 0, 3, 2);
  } else {
    b |= __builtin_shufflevector(b, b, 1, 0);
  }
  return b[0] != 0;
}
/// True when every lane of `m` is true.
template <std::size_t W>
DPEMS_SIMD_INLINE bool all(const mask<W>& m) noexcept {
  return !any(!m);
}

/// Lane-wise e^x, for doubles and batches by the same formula (so a batch's lanes equal the
/// double results, up to contraction into fused multiply-adds): x = k ln 2 + r with
/// |r| <= ln 2 / 2, e^r by its Taylor polynomial of degree 12, times 2^(k/2) twice, built in
/// the exponent bits. Within 2 units in the last place of `std::exp` for normal results
/// (tests/test_simd.cpp measures it), subnormal results below x = -708.4, 0 below -745.2,
/// +inf above 709.78, NaN for NaN. Builtin operators only: one vector code path per
/// instruction set, no calls.
template <class T>
DPEMS_SIMD_INLINE T exp(const T& x) noexcept {
  constexpr double log2e = 1.4426950408889634, ln2_hi = 0.693147180369123816490,
                   ln2_lo = 1.90821492927058770002e-10, shifter = 6755399441055744.0;  // 1.5 2^52
  const T xc = min(max(x, T(-746.0)), T(709.8));  // beyond: 0 and inf by the scaling
  const T t = xc * log2e + shifter;               // k in the low bits of t's representation
  const T k = t - shifter;                        // round(x log2 e)
  const T r = (xc - k * ln2_hi) - k * ln2_lo;
  T p = 1.0 / 479001600.0;
  constexpr double c[12] = {
      1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0,
      1.0 / 120.0,      1.0 / 24.0,      1.0 / 6.0,      0.5,           1.0,          1.0};
  for (double ci : c) p = p * r + ci;
  // 2^k as 2^k1 2^k2 (k1 = floor(k / 2), k2 = k - k1, each an exponent field in range): t's
  // low bits hold k, its high bits cancel
  T s1, s2;
  if constexpr (is_batch_v<T>) {
    using F = typename detail::vec<T::size>::f;
    using I = typename detail::vec<T::size>::m;
    const I kb = (I)t.vector() - (I)T(shifter).vector();
    const I k1 = kb >> 1;
    s1 = T::from_vector((F)((k1 + 1023) << 52));
    s2 = T::from_vector((F)((kb - k1 + 1023) << 52));
  } else {
    std::int64_t tb, sb;
    std::memcpy(&tb, &t, sizeof tb);
    std::memcpy(&sb, &shifter, sizeof sb);
    const std::int64_t kb = tb - sb, k1 = kb >> 1;
    const std::int64_t b1 = (k1 + 1023) << 52, b2 = (kb - k1 + 1023) << 52;
    std::memcpy(&s1, &b1, sizeof s1);
    std::memcpy(&s2, &b2, sizeof s2);
  }
  return select(x != x, x, (p * s1) * s2);
}

/// The mask type of number type T: `bool` for double, `mask<W>` for `batch<W>`.
template <class T>
using mask_t = decltype(std::declval<const T&>() < std::declval<const T&>());

/// The state of a step in number type T: `std::array<T, N>` (`dpems::State<N>` for double).
template <std::size_t N, class T>
using State = std::array<T, N>;

/// The result of a step for W points: next states, stage costs and feasibility, lane by lane.
/// A lane with `feasible` false is infeasible whatever its other values.
template <std::size_t N, std::size_t W>
struct StepResult {
  std::array<batch<W>, N> next{};  ///< the states at the start of the next stage
  batch<W> cost{};                 ///< the stage costs
  mask<W> feasible{true};          ///< false: that point's arc is not allowed
};

namespace detail {
template <std::size_t N, class T>
struct result_of {
  using type = dpems::StepResult<N>;
};
template <std::size_t N, std::size_t W>
struct result_of<N, batch<W>> {
  using type = simd::StepResult<N, W>;
};
}  // namespace detail

/// The result type of a step in number type T: `dpems::StepResult<N>` for double,
/// `simd::StepResult<N, W>` for `batch<W>`. A model's step written as
/// `template <class T> ds::Result<N, T> step(const ds::State<N, T>& x, ...) const` is both the
/// model's `step` (T = double) and its vector step (docs/concepts.md, "The vector step").
template <std::size_t N, class T>
using Result = typename detail::result_of<N, T>::type;

namespace detail {
/// The cell of a uniform axis as a whole number `c` in [0, last] (held in a double) and the
/// weight `t - c`, from t = (x - lo) / step: `t >= 0 ? min(floor(t), last) : 0`, the formula of
/// `Axis::locate`, computed as `trunc(min(t, last))` (equal for t >= 0, and a conversion where
/// the hardware has one). NaN takes cell 0 and weight NaN.
template <class T>
DPEMS_SIMD_INLINE T cell_of(const T& t, double last) noexcept {
  const T c = select(t >= 0.0, min(t, T(last)), T(0.0));
  if constexpr (is_batch_v<T>) {
    using V = typename T::vector_type;
    using I = typename vec<T::size>::i;
    return T::from_vector(__builtin_convertvector(__builtin_convertvector(c.vector(), I), V));
  } else {
    return static_cast<double>(static_cast<std::int32_t>(c));
  }
}

/// `p[i]` for each lane of a whole-number index held in a double (a gather).
template <class T>
DPEMS_SIMD_INLINE T gather(const double* p, const T& index) noexcept {
  if constexpr (is_batch_v<T>) {
    using I = typename vec<T::size>::i;
    const I i = __builtin_convertvector(index.vector(), I);
    return [&]<std::size_t... L>(std::index_sequence<L...>) {
      return T::from_vector(typename T::vector_type{p[i[L]]...});
    }
    (std::make_index_sequence<T::size>{});
  } else {
    return p[static_cast<std::int32_t>(index)];
  }
}

/// `x` clamped to [lo, hi]: `x < lo ? lo : (x > hi ? hi : x)` (NaN stays NaN).
template <class T>
DPEMS_SIMD_INLINE T clamp_to(const T& x, double lo, double hi) noexcept {
  return select(x < lo, T(lo), select(x > hi, T(hi), x));
}

/// The uniform axis of a table, checked: at least two points, uniform, fewer than 2^31
/// table entries.
inline void check_axis(const Axis& a, const std::string& where) {
  if (a.size() < 2)
    dpems::detail::fail_input(where, "at least 2 breakpoints", std::to_string(a.size()),
                              "a table needs two points to interpolate");
  if (!a.is_uniform())
    dpems::detail::fail_input(where, "uniform breakpoints", "breakpoints of unequal spacing",
                              "resample the table on a uniform axis (dpems::Axis::uniform)");
}
inline void check_values(const std::vector<double>& v, std::size_t n, const std::string& name) {
  if (n >= (std::size_t{1} << 31))
    dpems::detail::fail_input(name, "fewer than 2^31 values", std::to_string(n), "split the table");
  if (v.size() != n)
    dpems::detail::fail_input(name, std::to_string(n) + " values (one per breakpoint)",
                              std::to_string(v.size()), "give one value per breakpoint");
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      dpems::detail::fail_input(name, "finite values",
                                dpems::detail::num(v[i]) + " at index " + std::to_string(i),
                                "replace NaN/inf entries");
}
}  // namespace detail

/// y(x) by linear interpolation over uniform breakpoints, for x a double or a batch. The
/// formula is `hev::Table1D`'s for a uniform axis (so are the results, up to contraction):
/// cell by `Axis::locate`, then `y[i] + w * (y[i + 1] - y[i])`.
class UniformTable1D {
 public:
  /// An empty table (not to be evaluated).
  UniformTable1D() = default;
  /// Values `y` at the points of `x` (uniform, at least 2 points); `name` appears in errors.
  UniformTable1D(const Axis& x, std::vector<double> y, const std::string& name = "table")
      : y_(std::move(y)) {
    detail::check_axis(x, name + " breakpoints");
    detail::check_values(y_, x.size(), name);
    lo_ = x.lo();
    hi_ = x.hi();
    inv_step_ = x.inv_step();
    last_ = static_cast<double>(x.size() - 2);
  }
  /// Linear interpolation; outside the breakpoints the first or last segment is extended.
  /// NaN gives NaN.
  template <class T>
  DPEMS_SIMD_INLINE T operator()(const T& x) const noexcept {
    const T t = (x - lo_) * inv_step_;
    const T c = detail::cell_of(t, last_);
    const T w = t - c;
    const double* y = y_.data();
    const T a = detail::gather(y, c), b = detail::gather(y + 1, c);
    return a + w * (b - a);
  }
  /// Linear interpolation with x clamped to the breakpoints (NaN gives NaN).
  template <class T>
  DPEMS_SIMD_INLINE T clamped(const T& x) const noexcept {
    return (*this)(detail::clamp_to(x, lo_, hi_));
  }
  /// First breakpoint.
  double x_min() const noexcept { return lo_; }
  /// Last breakpoint.
  double x_max() const noexcept { return hi_; }
  /// The values, one per breakpoint.
  const std::vector<double>& values() const noexcept { return y_; }

 private:
  double lo_ = 0, hi_ = 0, inv_step_ = 0, last_ = 0;
  std::vector<double> y_;
};

/// z(x, y) by bilinear interpolation on uniform breakpoints, values row-major (x outer), for
/// x and y doubles or batches. The formula is `hev::Table2D`'s for uniform axes: along y in
/// the rows x_i and x_i+1, then along x.
class UniformTable2D {
 public:
  /// An empty table (not to be evaluated).
  UniformTable2D() = default;
  /// Values `z` (row-major, x outer) at the points of `x` and `y` (uniform, at least 2 points
  /// each); `name` appears in errors.
  UniformTable2D(const Axis& x, const Axis& y, std::vector<double> z,
                 const std::string& name = "map")
      : z_(std::move(z)) {
    detail::check_axis(x, name + " first-axis breakpoints");
    detail::check_axis(y, name + " second-axis breakpoints");
    detail::check_values(z_, x.size() * y.size(), name);
    lo_[0] = x.lo();
    lo_[1] = y.lo();
    hi_[0] = x.hi();
    hi_[1] = y.hi();
    inv_step_[0] = x.inv_step();
    inv_step_[1] = y.inv_step();
    last_[0] = static_cast<double>(x.size() - 2);
    last_[1] = static_cast<double>(y.size() - 2);
    row_ = static_cast<double>(y.size());
  }
  /// Bilinear interpolation (extrapolates outside). NaN in either argument gives NaN.
  template <class T>
  DPEMS_SIMD_INLINE T operator()(const T& x, const T& y) const noexcept {
    const T tx = (x - lo_[0]) * inv_step_[0], ty = (y - lo_[1]) * inv_step_[1];
    const T cx = detail::cell_of(tx, last_[0]), cy = detail::cell_of(ty, last_[1]);
    const T wx = tx - cx, wy = ty - cy;
    const T base = cx * row_ + cy;  // whole numbers below 2^31: exact, fused or not
    const double* r0 = z_.data();
    const double* r1 = r0 + static_cast<std::ptrdiff_t>(row_);
    const T a0 = detail::gather(r0, base), a1 = detail::gather(r0 + 1, base);
    const T b0 = detail::gather(r1, base), b1 = detail::gather(r1 + 1, base);
    const T a = a0 + wy * (a1 - a0);
    const T b = b0 + wy * (b1 - b0);
    return a + wx * (b - a);
  }
  /// Bilinear interpolation with both arguments clamped to the map (NaN gives NaN).
  template <class T>
  DPEMS_SIMD_INLINE T clamped(const T& x, const T& y) const noexcept {
    return (*this)(detail::clamp_to(x, lo_[0], hi_[0]), detail::clamp_to(y, lo_[1], hi_[1]));
  }
  /// The values, row-major (x outer).
  const std::vector<double>& values() const noexcept { return z_; }

 private:
  double lo_[2] = {0, 0}, hi_[2] = {0, 0}, inv_step_[2] = {0, 0}, last_[2] = {0, 0};
  double row_ = 0;
  std::vector<double> z_;
};

/// Whether model M's step in form F (plain: `step`, split: `step_prepared`; by default the
/// form the engine runs) is a vector step: a template over its number type that also takes
/// `State<N, batch<W>>` and returns `StepResult<N, W>`, for the widths of the vector kernels
/// (W = 4 and 8). The engine then runs it W points per call (docs/concepts.md, "The vector
/// step"). A model opts out with `static constexpr bool vector_step = false`. A signature slip
/// (another return type, a parameter that is not a template) makes this false and the model
/// runs one point at a time: `static_assert(dpems::simd::vector_step<MyModel>());` says so at
/// compile time.
template <class M, ModelForm F = form_of<M>()>
constexpr bool vector_step() noexcept {
  constexpr std::size_t N = M::state_dim;
  if constexpr (requires { M::vector_step; }) {
    if constexpr (!M::vector_step) return false;
  }
  if constexpr (F == ModelForm::plain) {
    return requires(const M& m, const State<N, batch<4>>& x4, const State<N, batch<8>>& x8,
                    const Control<M::control_dim>& u, const typename M::Exogenous& w,
                    const Stage& s) {
      { m.step(x4, u, w, s) } -> std::same_as<StepResult<N, 4>>;
      { m.step(x8, u, w, s) } -> std::same_as<StepResult<N, 8>>;
    };
  } else if constexpr (F == ModelForm::split && form_of<M>() != ModelForm::plain) {
    return requires(const M& m, const State<N, batch<4>>& x4, const State<N, batch<8>>& x8,
                    const typename M::Prepared& p, const Stage& s) {
      { m.step_prepared(x4, p, s) } -> std::same_as<StepResult<N, 4>>;
      { m.step_prepared(x8, p, s) } -> std::same_as<StepResult<N, 8>>;
    };
  } else {
    return false;
  }
}

}  // namespace dpems::simd
