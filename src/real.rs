//! The floating-point abstraction that lets one implementation of the numerics run in `f64`
//! (the reference) and in `f32` (the mirror of the GPU shaders).

/// A real scalar: `f32` or `f64`.
///
/// Built on nalgebra's [`nalgebra::RealField`] so that rotations and fixed-size vectors read like
/// the paper, plus two conversions the numerics need.
pub trait Real: nalgebra::RealField + Copy + Send + Sync + 'static + std::fmt::Debug {
    /// The value `x` rounded to this type.
    fn c(x: f64) -> Self;
    /// This value widened to `f64` (exact for both implementors).
    fn to_f64(self) -> f64;
    /// A `u32` converted to this type (exact up to 2^24 in `f32`).
    fn of_u32(x: u32) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn of_u32(x: u32) -> Self {
        x as f64
    }
}

impl Real for f32 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn of_u32(x: u32) -> Self {
        x as f32
    }
}

/// `sig(x)^p = sign(x) |x|^p`: the signed power used by every finite-time term.
#[inline(always)]
pub fn sig<T: Real>(x: T, p: T) -> T {
    if x == T::zero() {
        T::zero()
    } else {
        x.signum() * x.abs().powf(p)
    }
}

/// `sign(x) sqrt(|x|)`, the common case `sig(x)^(1/2)`, without `powf`.
#[inline(always)]
pub fn sig_sqrt<T: Real>(x: T) -> T {
    if x == T::zero() {
        T::zero()
    } else {
        x.signum() * x.abs().sqrt()
    }
}
