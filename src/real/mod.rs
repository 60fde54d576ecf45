//! The number types the numerics run on.
//!
//! [`Num`] is what the closed loop needs: arithmetic, a handful of transcendental functions,
//! lane-wise comparisons giving a mask, and a select. It is implemented by the scalars `f64` (the
//! reference) and `f32` (the mirror of the GPU shaders), and by SIMD packs of them
//! ([`crate::real::lanes`]: 4 `f64` or 8 `f32` instances per register), so that one implementation of
//! the model and the controller integrates one instance or a pack of instances in lockstep.
//!
//! [`Real`] is a scalar [`Num`]: it adds ordering and the conversions that the drivers, the
//! accumulators and the I/O need.
//!
//! The transcendental functions of every implementor, the scalars included, are the ones of the
//! `wide` crate's SIMD packs (Agner Fog's vector class library, within a few ulp of the correctly
//! rounded value). The scalars evaluate them on a splatted pack and take lane 0, so that an
//! instance integrated alone and the same instance integrated in any lane of a pack give
//! bit-identical results (tested in `sim::pack`).

pub mod lanes;

use std::ops::{
    Add, AddAssign, BitAnd, BitOr, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign,
};

/// A lane mask: `bool` for scalars, an all-ones/all-zeros pattern per lane for packs.
pub trait Mask:
    Copy
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + Not<Output = Self>
    + Send
    + Sync
    + std::fmt::Debug
{
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Whether every lane is set.
    fn all(self) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
}

/// A real number, or a pack of `LANES` of them operated on lane by lane.
pub trait Num:
    Copy
    + Send
    + Sync
    + 'static
    + std::fmt::Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    /// The scalar of one lane.
    type Scalar: Real;
    /// What a lane-wise comparison gives.
    type Mask: Mask;
    /// Number of lanes (1 for a scalar).
    const LANES: usize;

    /// Every lane set to `x`.
    fn splat(x: Self::Scalar) -> Self;
    /// The value `x` rounded to the lane type, in every lane.
    #[inline(always)]
    fn c(x: f64) -> Self {
        Self::splat(Self::Scalar::from_f64(x))
    }
    #[inline(always)]
    fn zero() -> Self {
        Self::c(0.0)
    }
    #[inline(always)]
    fn one() -> Self {
        Self::c(1.0)
    }
    #[inline(always)]
    fn pi() -> Self {
        Self::c(std::f64::consts::PI)
    }
    #[inline(always)]
    fn frac_pi_2() -> Self {
        Self::c(std::f64::consts::FRAC_PI_2)
    }
    #[inline(always)]
    fn two_pi() -> Self {
        Self::c(std::f64::consts::TAU)
    }

    /// The pack of `a[0..LANES]`.
    fn from_lanes(a: &[Self::Scalar]) -> Self;
    /// Lane `i` (`i < LANES`).
    fn lane(self, i: usize) -> Self::Scalar;
    /// The pack with lane `i` set to `x`.
    fn with_lane(self, i: usize, x: Self::Scalar) -> Self;
    /// Bit `i` set where lane `i` of `m` is set.
    fn bits(m: Self::Mask) -> u32;

    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn sin_cos(self) -> (Self, Self);
    #[inline(always)]
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// `atan2(self, x)`, with `atan2(0, 0) = 0`.
    fn atan2(self, x: Self) -> Self;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    /// `ln(1 + self)`, accurate near 0.
    fn ln_1p(self) -> Self;
    fn tanh(self) -> Self;

    fn is_finite(self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn eq_mask(self, o: Self) -> Self::Mask;
    /// The mask with no lane set.
    #[inline(always)]
    fn mask_none() -> Self::Mask {
        Self::zero().lt(Self::zero())
    }
    /// Lane-wise `if m { a } else { b }`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;

    /// `-1`, `0` (for `+-0`) or `+1`.
    #[inline(always)]
    fn sign(self) -> Self {
        let s = Self::select(self.lt(Self::zero()), -Self::one(), Self::one());
        Self::select(self.eq_mask(Self::zero()), Self::zero(), s)
    }
}

/// A real scalar: `f32` or `f64`.
pub trait Real: Num<Scalar = Self, Mask = bool> + PartialOrd + Default {
    /// `x` rounded to this type.
    fn from_f64(x: f64) -> Self;
    /// This value widened to `f64` (exact for both implementors).
    fn to_f64(self) -> f64;
    /// A `u32` converted to this type (exact up to 2^24 in `f32`).
    fn of_u32(x: u32) -> Self;
}

macro_rules! scalar_num {
    ($t:ty, $pack:ty, $($f:ident),*) => {
        impl Num for $t {
            type Scalar = $t;
            type Mask = bool;
            const LANES: usize = 1;
            #[inline(always)]
            fn splat(x: $t) -> Self {
                x
            }
            #[inline(always)]
            fn c(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn from_lanes(a: &[$t]) -> Self {
                a[0]
            }
            #[inline(always)]
            fn lane(self, _i: usize) -> $t {
                self
            }
            #[inline(always)]
            fn with_lane(self, _i: usize, x: $t) -> Self {
                x
            }
            #[inline(always)]
            fn bits(m: bool) -> u32 {
                m as u32
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                let (s, c) = <$pack>::splat(self).sin_cos();
                (s.as_array()[0], c.as_array()[0])
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                <$pack>::splat(self).atan2(<$pack>::splat(x)).as_array()[0]
            }
            $(
                #[inline(always)]
                fn $f(self) -> Self {
                    <$pack>::splat(self).$f().as_array()[0]
                }
            )*
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn gt(self, o: Self) -> bool {
                self > o
            }
            #[inline(always)]
            fn eq_mask(self, o: Self) -> bool {
                self == o
            }
            #[inline(always)]
            fn select(m: bool, a: Self, b: Self) -> Self {
                if m {
                    a
                } else {
                    b
                }
            }
        }

        impl Real for $t {
            #[inline(always)]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn of_u32(x: u32) -> Self {
                x as $t
            }
        }
    };
}

// The one-argument functions that go through a splatted pack.
scalar_num!(f64, crate::real::lanes::PackF64, exp, ln, ln_1p, tanh);
scalar_num!(f32, crate::real::lanes::PackF32, exp, ln, ln_1p, tanh);

/// `sign(x) sqrt(|x|)`, the finite-time power `sig(x)^(1/2)` (0 at 0).
#[inline(always)]
pub fn sig_sqrt<T: Num>(x: T) -> T {
    x.sign() * x.abs().sqrt()
}
