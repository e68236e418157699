//! Lanes: the number type the vehicle's and the controller's mathematics are written over, so
//! that one piece of code steps one follower (`f64`) or several at once ([`F64x4`], one follower
//! per lane, one instruction for the four).
//!
//! Every operation of a lane type is the IEEE-754 operation of `f64` on each lane, in the same
//! order, without contraction into fused multiply-adds: a lane of a lane-stepped run equals the
//! one-follower run bit for bit. sin and cos are `libm::sincos` written out over the lanes (its
//! argument reduction for |x| ≤ 9π/4 and its kernels, the same operations in the same order;
//! a lane outside that range, near a multiple of π/2, ∞ or NaN sends the four to `libm::sincos`
//! one lane at a time); tanh is called once per lane, with the function the scalar code calls.
//!
//! A comparison gives a [`LaneMask`] (one truth value per lane), so that a branch of the scalar
//! code becomes a `select` and a check that fails names the lane (the follower) it failed in.
//!
//! [`F64x4`] is a plain aligned array rather than a SIMD crate's vector (`wide`'s `f64x4`, say):
//! for +, −, ×, ÷, √, compares and blends the compiler emits the same single AVX2 instruction
//! per operation from the array loops (checked in the assembly), and what must match the
//! one-follower path bit for bit beyond them (sin, cos, tanh) is libm's, which a SIMD crate's
//! own approximations are not.

use nalgebra::{ClosedAddAssign, ClosedDivAssign, ClosedMulAssign, ClosedSubAssign};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// One truth value per lane.
pub trait LaneMask: Copy + Debug {
    /// True in some lane.
    fn any(self) -> bool;
    /// True in every lane.
    fn all(self) -> bool;
    /// The first lane in which it is true.
    fn first(self) -> Option<usize>;
    /// True in this lane or in the other's.
    fn or(self, other: Self) -> Self;
    /// True where this is false.
    fn not(self) -> Self;
    /// True in this lane and in the other's.
    fn and(self, other: Self) -> Self;
    /// Whether it is true in lane `i`.
    fn lane(self, i: usize) -> bool;
}

impl LaneMask for bool {
    #[inline]
    fn any(self) -> bool {
        self
    }
    #[inline]
    fn all(self) -> bool {
        self
    }
    #[inline]
    fn first(self) -> Option<usize> {
        self.then_some(0)
    }
    #[inline]
    fn or(self, other: Self) -> Self {
        self | other
    }
    #[inline]
    fn not(self) -> Self {
        !self
    }
    #[inline]
    fn and(self, other: Self) -> Self {
        self & other
    }
    #[inline]
    fn lane(self, _: usize) -> bool {
        self
    }
}

/// A number of one or more lanes: `f64` (one follower) or [`F64x4`] (four).
pub trait Lane:
    nalgebra::Scalar
    + Copy
    + Send
    + Sync
    + num_traits::Zero
    + ClosedAddAssign
    + ClosedSubAssign
    + ClosedMulAssign
    + ClosedDivAssign
    + Neg<Output = Self>
{
    /// How many followers one value carries.
    const WIDTH: usize;
    /// Its comparisons' result.
    type Mask: LaneMask;

    /// The same number in every lane.
    fn splat(x: f64) -> Self;
    /// Lane `i` (`i < WIDTH`).
    fn lane(self, i: usize) -> f64;
    /// `f` of each lane, called once per lane.
    fn map_lanes(self, f: impl Fn(f64) -> f64) -> Self;
    /// `f` of each lane of the two, called once per lane.
    fn zip_lanes(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self;
    /// sin and cos of each lane (`libm::sincos`, one argument reduction for both).
    fn sin_cos(self) -> (Self, Self);
    /// |x| of each lane.
    fn abs(self) -> Self;
    /// √x of each lane (IEEE-754: correctly rounded, as `f64::sqrt`).
    fn sqrt(self) -> Self;
    /// sgn(x) with sgn(0) = 0 and sgn(NaN) = NaN ([`crate::sign::sgn`]).
    fn sgn(self) -> Self;
    /// |self| with the sign of `sign`, per lane (`f64::copysign`).
    fn copysign(self, sign: Self) -> Self;
    /// tanh of each lane (`f64::tanh`, called once per lane).
    fn tanh(self) -> Self;
    /// The larger of the two per lane, the number if the other is NaN (`f64::max`).
    fn max(self, other: Self) -> Self;
    /// x = y, per lane (false with a NaN; 0 = −0).
    fn eq(self, other: Self) -> Self::Mask;
    /// x < y, per lane (false with a NaN).
    fn lt(self, other: Self) -> Self::Mask;
    /// x ≤ y, per lane (false with a NaN).
    fn le(self, other: Self) -> Self::Mask;
    /// Not ±∞ or NaN, per lane.
    fn is_finite(self) -> Self::Mask;
    /// `if mask { a } else { b }`, per lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// The same bits in every lane (NaN equal to the same NaN, 0 unequal to −0).
    fn bits_eq(self, other: Self) -> bool;
}

/// A check that failed in one lane: the follower of lane `lane`, and what failed.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneFault {
    /// The lane (the follower's place in its lane set; 0 for one follower).
    pub lane: usize,
    /// What failed there.
    pub error: crate::CoreError,
}

/// What a failed check does to the step it is in. [`StopAtFault`] ends the step there (one
/// follower's step, and any caller that needs the state left as the failing check found it);
/// [`LowestLaneFault`] lets every lane finish the step and keeps the fault of the lowest lane
/// that had one, at that lane's first failing check: what the same followers stepped one at a
/// time would report first, since each stops at its own first failure and the lowest is named.
/// (A lane that failed goes on with the values that failed, which harms no other lane: lanes
/// never mix. Nothing in a step indexes by a value, so this cannot panic.)
pub trait OnFault {
    /// `Err` to end the step now, `Ok` to go on.
    fn check(&mut self, result: Result<(), LaneFault>) -> Result<(), LaneFault>;
}

/// Ends the step at the first failed check ([`OnFault`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct StopAtFault;

impl OnFault for StopAtFault {
    #[inline(always)]
    fn check(&mut self, result: Result<(), LaneFault>) -> Result<(), LaneFault> {
        result
    }
}

/// Lets every lane finish the step and keeps the lowest lane's first fault ([`OnFault`]).
#[derive(Debug, Clone, Default)]
pub struct LowestLaneFault {
    fault: Option<LaneFault>,
}

impl LowestLaneFault {
    /// The fault kept, if any check failed.
    pub fn into_result(self) -> Result<(), LaneFault> {
        self.fault.map_or(Ok(()), Err)
    }
}

impl OnFault for LowestLaneFault {
    #[inline(always)]
    fn check(&mut self, result: Result<(), LaneFault>) -> Result<(), LaneFault> {
        if let Err(fault) = result {
            self.keep(fault);
        }
        Ok(())
    }
}

impl LowestLaneFault {
    /// A lane's later fault never replaces its first; a lower lane's fault replaces a higher's.
    #[cold]
    #[inline(never)]
    fn keep(&mut self, fault: LaneFault) {
        if self
            .fault
            .as_ref()
            .map_or(true, |kept| fault.lane < kept.lane)
        {
            self.fault = Some(fault);
        }
    }
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    type Mask = bool;

    #[inline]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline]
    fn lane(self, _: usize) -> f64 {
        self
    }
    #[inline]
    fn map_lanes(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline]
    fn zip_lanes(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        f(self, other)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        libm::sincos(self)
    }
    #[inline]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline]
    fn sgn(self) -> Self {
        crate::sign::sgn(self)
    }
    #[inline]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline]
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline]
    fn bits_eq(self, other: Self) -> bool {
        self.to_bits() == other.to_bits()
    }
}

/// Four followers' numbers, one per lane: a plain array whose element-wise loops the compiler
/// turns into one AVX2 instruction each (x86-64-v3, `.cargo/config.toml`), or two SSE2 ones.
#[derive(Clone, Copy, PartialEq, Debug, Default)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; 4]);

/// A truth value per lane of an [`F64x4`], held as the vector compare instructions give it:
/// every bit of a lane set where it is true, none where it is false. A select is then a blend
/// and any, all, first read the lanes' top bits at once.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
#[repr(C, align(32))]
pub struct Mask4([u64; 4]);

impl Mask4 {
    /// The mask true in the lanes where `lanes` is.
    #[inline]
    pub fn from_bools(lanes: [bool; 4]) -> Self {
        Mask4(lanes.map(|b| 0u64.wrapping_sub(u64::from(b))))
    }

    /// The lanes as bools.
    #[inline]
    pub fn to_bools(self) -> [bool; 4] {
        self.0.map(|m| m != 0)
    }

    /// Bit i set where lane i is true.
    #[inline(always)]
    fn bits(self) -> u32 {
        let top = self.0.map(|m| (m >> 63) as u32);
        top[0] | (top[1] << 1) | (top[2] << 2) | (top[3] << 3)
    }
}

impl LaneMask for Mask4 {
    #[inline]
    fn any(self) -> bool {
        self.bits() != 0
    }
    #[inline]
    fn all(self) -> bool {
        self.bits() == 0b1111
    }
    #[inline]
    fn first(self) -> Option<usize> {
        let bits = self.bits();
        (bits != 0).then(|| bits.trailing_zeros() as usize)
    }
    #[inline]
    fn or(self, other: Self) -> Self {
        Mask4(std::array::from_fn(|i| self.0[i] | other.0[i]))
    }
    #[inline]
    fn not(self) -> Self {
        Mask4(self.0.map(|b| !b))
    }
    #[inline]
    fn and(self, other: Self) -> Self {
        Mask4(std::array::from_fn(|i| self.0[i] & other.0[i]))
    }
    #[inline]
    fn lane(self, i: usize) -> bool {
        self.0[i] != 0
    }
}

impl F64x4 {
    #[inline(always)]
    fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        F64x4(std::array::from_fn(|i| f(self.0[i], other.0[i])))
    }
    #[inline(always)]
    fn test(self, other: Self, f: impl Fn(f64, f64) -> bool) -> Mask4 {
        Mask4(std::array::from_fn(|i| {
            0u64.wrapping_sub(u64::from(f(self.0[i], other.0[i])))
        }))
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $assign:ident, $assign_method:ident, $op:tt) => {
        impl $trait for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $method(self, other: F64x4) -> F64x4 {
                self.zip(other, |a, b| a $op b)
            }
        }
        impl $assign for F64x4 {
            #[inline(always)]
            fn $assign_method(&mut self, other: F64x4) {
                *self = *self $op other;
            }
        }
    };
}
lane_op!(Add, add, AddAssign, add_assign, +);
lane_op!(Sub, sub, SubAssign, sub_assign, -);
lane_op!(Mul, mul, MulAssign, mul_assign, *);
lane_op!(Div, div, DivAssign, div_assign, /);

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        F64x4(self.0.map(|a| -a))
    }
}

impl num_traits::Zero for F64x4 {
    #[inline]
    fn zero() -> Self {
        F64x4([0.0; 4])
    }
    #[inline]
    fn is_zero(&self) -> bool {
        self.0.iter().all(|a| *a == 0.0)
    }
}

impl Lane for F64x4 {
    const WIDTH: usize = 4;
    type Mask = Mask4;

    #[inline]
    fn splat(x: f64) -> Self {
        F64x4([x; 4])
    }
    #[inline]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline]
    fn map_lanes(self, f: impl Fn(f64) -> f64) -> Self {
        F64x4(self.0.map(f))
    }
    #[inline]
    fn zip_lanes(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        self.zip(other, f)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        // every lane within 9π/4 (a pitch, any heading kept within ±π): libm's own reduction
        // by n·π/2 of those sizes and its kernels, four lanes at once; otherwise (a lane near
        // a multiple of π/2 where libm reduces by its medium method, beyond 9π/4, ∞, NaN) each
        // lane calls libm::sincos
        let high = self.0.map(|x| ((x.to_bits() >> 32) as u32) & 0x7fff_ffff);
        if high.iter().all(|&h| h <= SMALL_HIGH_WORD) {
            tiny_as_libm(self, high, sin_cos_kernels(self, F64x4::splat(0.0), None))
        } else if let Some(quadrants) = simple_quadrants(self, high) {
            sin_cos_reduced(self, high, quadrants)
        } else {
            let sc = self.0.map(libm::sincos);
            (F64x4(sc.map(|p| p.0)), F64x4(sc.map(|p| p.1)))
        }
    }
    #[inline]
    fn abs(self) -> Self {
        F64x4(self.0.map(f64::abs))
    }
    #[inline]
    fn sqrt(self) -> Self {
        F64x4(self.0.map(f64::sqrt))
    }
    #[inline]
    fn sgn(self) -> Self {
        // crate::sign::sgn as a blend: ±1 with the sign of x, or x itself where it is ±0 or NaN
        let unit = F64x4::splat(1.0).copysign(self);
        let zero_or_nan = self.eq(F64x4::splat(0.0)).or(self.eq(self).not());
        F64x4::select(zero_or_nan, self, unit)
    }
    #[inline]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline]
    fn tanh(self) -> Self {
        F64x4(self.0.map(f64::tanh))
    }
    #[inline]
    fn max(self, other: Self) -> Self {
        self.zip(other, f64::max)
    }
    #[inline]
    fn eq(self, other: Self) -> Mask4 {
        self.test(other, |a, b| a == b)
    }
    #[inline]
    fn lt(self, other: Self) -> Mask4 {
        self.test(other, |a, b| a < b)
    }
    #[inline]
    fn le(self, other: Self) -> Mask4 {
        self.test(other, |a, b| a <= b)
    }
    #[inline]
    fn is_finite(self) -> Mask4 {
        // |x| < ∞: false for ±∞ and NaN
        self.abs().lt(F64x4::splat(f64::INFINITY))
    }
    #[inline]
    fn select(mask: Mask4, a: Self, b: Self) -> Self {
        F64x4(std::array::from_fn(|i| {
            let m = mask.0[i];
            f64::from_bits((a.0[i].to_bits() & m) | (b.0[i].to_bits() & !m))
        }))
    }
    #[inline]
    fn bits_eq(self, other: Self) -> bool {
        (0..4).all(|i| self.0[i].to_bits() == other.0[i].to_bits())
    }
}

/// The high word of |x| up to which `libm::sincos` evaluates its kernels without reducing the
/// argument (|x| ≲ π/4), and below which it returns (x, 1) (|x| < 2⁻²⁷·√2).
const SMALL_HIGH_WORD: u32 = 0x3fe9_21fb;
const TINY_HIGH_WORD: u32 = 0x3e46_a09e;

/// `libm`'s sin and cos kernels (FreeBSD's k_sin.c and k_cos.c, Sun Microsystems 1993) at
/// x + y (|y| ≤ ½ ulp of x: the tail of a reduced argument), written out over four lanes with
/// the same constants (given by their bits, as libm's sources give them) and the same
/// operations in the same order. k_sin takes its `iy = 0` form (y known to be 0, the unreduced
/// argument) in the lanes of `reduced` that are false, or everywhere without `reduced`.
#[inline(always)]
fn sin_cos_kernels(x: F64x4, y: F64x4, reduced: Option<Mask4>) -> (F64x4, F64x4) {
    let k = F64x4::splat;
    let s1 = k(f64::from_bits(0xbfc5_5555_5555_5549));
    let s2 = k(f64::from_bits(0x3f81_1111_1110_f8a6));
    let s3 = k(f64::from_bits(0xbf2a_01a0_19c1_61d5));
    let s4 = k(f64::from_bits(0x3ec7_1de3_57b1_fe7d));
    let s5 = k(f64::from_bits(0xbe5a_e5e6_8a2b_9ceb));
    let s6 = k(f64::from_bits(0x3de5_d93a_5acf_d57c));
    let c1 = k(f64::from_bits(0x3fa5_5555_5555_554c));
    let c2 = k(f64::from_bits(0xbf56_c16c_16c1_5177));
    let c3 = k(f64::from_bits(0x3efa_01a0_19cb_1590));
    let c4 = k(f64::from_bits(0xbe92_7e4f_809c_52ad));
    let c5 = k(f64::from_bits(0x3e21_ee9e_bdb4_b1c4));
    let c6 = k(f64::from_bits(0xbda8_fae9_be88_38d4));
    let z = x * x;
    let w = z * z;
    // k_sin(x, y, iy)
    let r = s2 + z * (s3 + z * s4) + z * w * (s5 + z * s6);
    let v = z * x;
    let unreduced = x + v * (s1 + z * r);
    let sin = match reduced {
        None => unreduced,
        Some(m) => {
            let tail = x - ((z * (k(0.5) * y - v * r) - y) - v * s1);
            F64x4::select(m, tail, unreduced)
        }
    };
    // k_cos(x, y)
    let r = z * (c1 + z * (c2 + z * c3)) + w * w * (c4 + z * (c5 + z * c6));
    let hz = k(0.5) * z;
    let w = k(1.0) - hz;
    let cos = w + (((k(1.0) - w) - hz) + (z * r - x * y));
    (sin, cos)
}

/// Upper bounds of |x|'s high word up to which libm's rem_pio2 reduces by n = 1, 2, 3, 4 times
/// π/2 with one subtraction of its two-part π/2 (|x| ≲ 3π/4, 5π/4, 7π/4, 9π/4).
const REDUCE_BY: [u32; 4] = [0x4002_d97c, 0x400f_6a7a, 0x4015_fdbc, 0x401c_463b];

/// Per lane, the n of libm's reduction x − n·π/2 when every lane is one libm reduces by a
/// single subtraction of n·π/2 (n = 0 for the unreduced |x| ≲ π/4); `None` when a lane is
/// larger, near a multiple of π/2 where libm uses its medium method instead, ∞ or NaN.
#[inline(always)]
fn simple_quadrants(x: F64x4, high: [u32; 4]) -> Option<[i32; 4]> {
    let mut n = [0i32; 4];
    for i in 0..4 {
        let h = high[i];
        if h <= SMALL_HIGH_WORD {
            continue;
        }
        // rem_pio2's cancellation cases: |x| ≈ π/2, π, 3π/2, 2π
        let near_multiple =
            (h <= REDUCE_BY[1] && (h & 0xfffff) == 0x921fb) || h == 0x4012_d97c || h == 0x4019_21fb;
        if near_multiple || h > REDUCE_BY[3] {
            return None;
        }
        let k = 1 + REDUCE_BY.iter().take_while(|&&b| h > b).count() as i32;
        n[i] = if x.0[i].is_sign_negative() { -k } else { k };
    }
    Some(n)
}

/// libm's sincos of lanes whose reduction is x − n·π/2 (`n` from [`simple_quadrants`]), the
/// tiny lanes (x, 1) as it returns them: the reduced argument y0 + y1 computed as rem_pio2
/// does (z = x − n·π/2₁, y0 = z − n·π/2₁ₜ, y1 = (z − y0) − n·π/2₁ₜ: x + c for a negative n
/// is x − (−c), the same bits), the kernels, and the quadrant n mod 4.
#[inline(always)]
fn sin_cos_reduced(x: F64x4, high: [u32; 4], n: [i32; 4]) -> (F64x4, F64x4) {
    // π/2 in two parts, libm's PIO2_1 and PIO2_1T
    let pio2_1 = f64::from_bits(0x3ff9_21fb_5440_0000);
    let pio2_1t = f64::from_bits(0x3dd0_b461_1a62_6331);
    // n·π/2₁ and n·π/2₁ₜ as libm's sources write them (a constant times PIO2_1, rounded once)
    let times = |c: f64| F64x4(n.map(|n| f64::from(n.abs()) * c));
    let sign = |v: F64x4| {
        F64x4(std::array::from_fn(
            |i| if n[i] < 0 { -v.0[i] } else { v.0[i] },
        ))
    };
    let (c1, c2) = (sign(times(pio2_1)), sign(times(pio2_1t)));
    let reduced = Mask4::from_bools(n.map(|n| n != 0));
    let z = x - c1;
    let y0 = z - c2;
    let y1 = (z - y0) - c2;
    let zero = F64x4::splat(0.0);
    let (y0, y1) = (
        F64x4::select(reduced, y0, x),
        F64x4::select(reduced, y1, zero),
    );
    let (s, c) = sin_cos_kernels(y0, y1, Some(reduced));
    let q = n.map(|n| n & 3);
    let is = |k: i32| Mask4::from_bools(q.map(|q| q == k));
    // n mod 4 = 0: (s, c); 1: (c, −s); 2: (−s, −c); 3: (−c, s)
    let swap = is(1).or(is(3));
    let (first, second) = (F64x4::select(swap, c, s), F64x4::select(swap, s, c));
    let sin = F64x4::select(is(2).or(is(3)), -first, first);
    let cos = F64x4::select(is(1).or(is(2)), -second, second);
    tiny_as_libm(x, high, (sin, cos))
}

/// (sin, cos) with the lanes of |x| < 2⁻²⁷·√2 (by the high word of |x|) replaced by (x, 1), as
/// `libm::sincos` returns them.
#[inline(always)]
fn tiny_as_libm(x: F64x4, high: [u32; 4], (sin, cos): (F64x4, F64x4)) -> (F64x4, F64x4) {
    let tiny = Mask4::from_bools(high.map(|h| h < TINY_HIGH_WORD));
    (
        F64x4::select(tiny, x, sin),
        F64x4::select(tiny, F64x4::splat(1.0), cos),
    )
}

/// A 5-vector of lanes: η, ν or a force of `T::WIDTH` followers.
pub type Vec5Of<T> = nalgebra::SVector<T, 5>;

/// ‖v‖² per lane, as nalgebra's `norm_squared` computes it for one follower (0 + vᵀv), bit for
/// bit.
#[inline]
pub fn norm_squared<T: Lane>(v: &Vec5Of<T>) -> T {
    T::splat(0.0) + v.dot(v)
}

/// Four followers' 5-vectors in lanes: lane `i` of every component is `vs[i]`.
#[inline]
pub fn gather5(vs: [&crate::Vec5; 4]) -> Vec5Of<F64x4> {
    // written out: nalgebra's from_fn builds the vector through a buffer of uninitialised
    // lanes, three times the instructions
    let c = |r: usize| F64x4([vs[0][r], vs[1][r], vs[2][r], vs[3][r]]);
    Vec5Of::new(c(0), c(1), c(2), c(3), c(4))
}

/// The followers' 5-vectors of a 5-vector of lanes written into `out` in lane order (the
/// inverse of [`gather5`]; at most four are written): one pass over the lanes, fewer
/// instructions than a [`lane5`] per follower.
#[inline(always)]
pub fn scatter5<'a>(v: &Vec5Of<F64x4>, out: impl IntoIterator<Item = &'a mut crate::Vec5>) {
    for (i, o) in out.into_iter().take(4).enumerate() {
        *o = crate::Vec5::new(v[0].0[i], v[1].0[i], v[2].0[i], v[3].0[i], v[4].0[i]);
    }
}

/// Lane `i` of a 5-vector of lanes, as one follower's 5-vector.
#[inline]
pub fn lane5<T: Lane>(v: &Vec5Of<T>, i: usize) -> crate::Vec5 {
    crate::Vec5::new(
        v[0].lane(i),
        v[1].lane(i),
        v[2].lane(i),
        v[3].lane(i),
        v[4].lane(i),
    )
}

/// Asserts that lane `i` of `lanes` is `alone` bit for bit (the lane tests of every block).
#[cfg(test)]
#[track_caller]
pub(crate) fn assert_lane_is(lanes: &Vec5Of<F64x4>, i: usize, alone: &crate::Vec5, what: &str) {
    assert_eq!(
        lane5(lanes, i).map(f64::to_bits),
        alone.map(f64::to_bits),
        "{what}, lane {i}"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The lowest lane's first fault is kept, whatever order the checks find them in: a
    /// higher lane's fault never replaces it, nor does the same lane's later one; a lower
    /// lane's does. Nothing failed: Ok.
    #[test]
    fn the_lowest_lanes_first_fault_is_kept() {
        let fault = |lane, quantity| LaneFault {
            lane,
            error: crate::CoreError::NonFinite {
                quantity,
                value: f64::INFINITY,
            },
        };
        let mut kept = LowestLaneFault::default();
        assert_eq!(kept.check(Ok(())), Ok(()));
        assert_eq!(kept.clone().into_result(), Ok(()));
        for (lane, quantity) in [(2, "first"), (3, "second"), (2, "third")] {
            assert_eq!(
                kept.check(Err(fault(lane, quantity))),
                Ok(()),
                "it lets lanes go on"
            );
        }
        assert_eq!(kept.clone().into_result(), Err(fault(2, "first")));
        kept.check(Err(fault(1, "fourth"))).unwrap();
        kept.check(Ok(())).unwrap();
        assert_eq!(kept.into_result(), Err(fault(1, "fourth")));
        assert_eq!(StopAtFault.check(Err(fault(0, "x"))), Err(fault(0, "x")));
    }

    fn special() -> impl Strategy<Value = f64> {
        prop_oneof![
            any::<f64>(),
            -1e3..1e3f64,
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(f64::MIN_POSITIVE / 2.0),
        ]
    }

    fn lanes() -> impl Strategy<Value = [f64; 4]> {
        [special(), special(), special(), special()]
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// Angles of every size class of `libm::sincos`: tiny, the unreduced kernels (the lane
    /// form), their boundary, and the reduced arguments.
    fn angle() -> impl Strategy<Value = f64> {
        prop_oneof![
            -0.8..0.8f64,
            -1e-8..1e-8f64,
            -4.0..4.0f64,
            -1e3..1e3f64,
            (0u64..64).prop_map(|k| f64::from_bits((u64::from(SMALL_HIGH_WORD) << 32) - 32 + k)),
            (0u64..64).prop_map(|k| -f64::from_bits((u64::from(TINY_HIGH_WORD) << 32) - 32 + k)),
            -7.5..7.5f64,
            // within 64 ulps of ±π/2, ±π, ±3π/2, ±2π, where x − n·π/2 cancels and libm reduces
            // by its medium method
            (1u32..5, 0u64..128, any::<bool>()).prop_map(|(m, k, negative)| {
                let x =
                    f64::from_bits((f64::from(m) * std::f64::consts::FRAC_PI_2).to_bits() + k - 64);
                if negative {
                    -x
                } else {
                    x
                }
            }),
            // either side of every high word at which libm's reduction changes its method:
            // n = 1, 2, 3, 4 and beyond, and the multiples of π/2 it reduces by its medium
            // method
            (0usize..9, 0u64..(1 << 33), any::<bool>()).prop_map(|(w, k, negative)| {
                let words = [
                    REDUCE_BY[0],
                    REDUCE_BY[1],
                    REDUCE_BY[2],
                    REDUCE_BY[3],
                    0x3ff9_21fb,
                    0x4009_21fb,
                    0x4012_d97c,
                    0x4019_21fb,
                    SMALL_HIGH_WORD,
                ];
                let x = f64::from_bits((u64::from(words[w]) << 32) + k - (1 << 32));
                if negative {
                    -x
                } else {
                    x
                }
            }),
            special(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]
        /// sin and cos of four lanes are `libm::sincos` of each lane bit for bit, whether every
        /// lane is small enough for the four-lane kernels or not.
        #[test]
        fn sin_cos_in_lanes_is_libm_bit_for_bit(
            a in [angle(), angle(), angle(), angle()],
            small in [-0.78..0.78f64, -0.78..0.78f64, -0.78..0.78f64, -0.78..0.78f64],
        ) {
            for x in [a, small] {
                let (s, c) = F64x4(x).sin_cos();
                for (i, xi) in x.into_iter().enumerate() {
                    let (sl, cl) = libm::sincos(xi);
                    prop_assert!(same(s.lane(i), sl), "sin {:e}: {:e} vs {:e}", xi, s.lane(i), sl);
                    prop_assert!(same(c.lane(i), cl), "cos {:e}: {:e} vs {:e}", xi, c.lane(i), cl);
                }
            }
        }
    }

    proptest! {
        /// Every operation of F64x4 is the f64 operation of each lane, bit for bit.
        #[test]
        fn each_lane_is_the_scalar_operation(a in lanes(), b in lanes()) {
            let (x, y) = (F64x4(a), F64x4(b));
            for i in 0..4 {
                let (p, q) = (a[i], b[i]);
                prop_assert!(same((x + y).lane(i), p + q));
                prop_assert!(same((x - y).lane(i), p - q));
                prop_assert!(same((x * y).lane(i), p * q));
                prop_assert!(same((x / y).lane(i), p / q));
                prop_assert!(same((-x).lane(i), -p));
                prop_assert!(same(x.abs().lane(i), p.abs()));
                prop_assert!(same(x.sqrt().lane(i), p.sqrt()));
                prop_assert!(same(x.sgn().lane(i), Lane::sgn(p)));
                prop_assert!(same(x.copysign(y).lane(i), p.copysign(q)));
                prop_assert!(same(x.tanh().lane(i), p.tanh()));
                prop_assert!(same(x.max(y).lane(i), p.max(q)));
                let (s, c) = x.sin_cos();
                let (sp, cp) = Lane::sin_cos(p);
                prop_assert!(same(s.lane(i), sp) && same(c.lane(i), cp));
                prop_assert_eq!(x.eq(y).lane(i), p == q);
                prop_assert_eq!(x.lt(y).lane(i), p < q);
                prop_assert_eq!(x.le(y).lane(i), p <= q);
                prop_assert_eq!(x.is_finite().lane(i), p.is_finite());
                prop_assert_eq!(x.lt(y).not().lane(i), p.partial_cmp(&q) != Some(std::cmp::Ordering::Less));
                prop_assert_eq!(x.lt(y).or(x.eq(y)).lane(i), p <= q);
                prop_assert_eq!(x.le(y).and(y.le(x)).lane(i), p == q);
                let smaller = if p < q { p } else { q };
                prop_assert!(same(F64x4::select(x.lt(y), x, y).lane(i), smaller));
            }
        }
    }

    proptest! {
        /// The lane ‖v‖² is nalgebra's `norm_squared` of each lane bit for bit.
        #[test]
        fn the_squared_norm_is_nalgebras(v in [lanes(), lanes(), lanes(), lanes(), lanes()]) {
            let v4 = Vec5Of::<F64x4>::from_fn(|r, _| F64x4(v[r]));
            let n4 = norm_squared(&v4);
            for i in 0..4 {
                prop_assert!(same(n4.lane(i), lane5(&v4, i).norm_squared()));
            }
        }
    }

    #[test]
    fn masks_say_where() {
        let m = Mask4::from_bools([false, false, true, true]);
        assert_eq!(m.to_bools(), [false, false, true, true]);
        assert!(m.any() && !Mask4::default().any());
        assert!(!m.all() && Mask4::from_bools([true; 4]).all());
        for i in 0..4 {
            let one = Mask4::from_bools(std::array::from_fn(|j| j == i));
            assert_eq!(one.first(), Some(i));
            assert!(one.any() && !one.all() && one.lane(i) && !one.not().lane(i));
        }
        assert_eq!(m.first(), Some(2));
        assert_eq!(Mask4::default().first(), None);
        assert_eq!(
            m.or(Mask4::from_bools([true, false, false, false])).first(),
            Some(0)
        );
        assert_eq!(
            m.and(Mask4::from_bools([true, true, false, true])).first(),
            Some(3)
        );
        assert_eq!(true.first(), Some(0));
        assert_eq!(false.first(), None);
    }

    #[test]
    fn gather_and_lane_are_inverse() {
        let vs: [crate::Vec5; 4] =
            std::array::from_fn(|i| crate::Vec5::from_fn(|r, _| (10 * i + r) as f64));
        let g = gather5([&vs[0], &vs[1], &vs[2], &vs[3]]);
        for (i, v) in vs.iter().enumerate() {
            assert_eq!(lane5(&g, i), *v);
        }
        let mut back = [crate::Vec5::zeros(); 4];
        scatter5(&g, back.iter_mut());
        assert_eq!(back, vs);
    }
}
