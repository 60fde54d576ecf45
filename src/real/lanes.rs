//! SIMD packs of instances: [`Num`] for the `wide` crate's `f64x4` (4 `f64` lanes) and `f32x8`
//! (8 `f32` lanes).
//!
//! With `-C target-cpu=native` (`.cargo/config.toml`) on an AVX2 machine each pack is one 256-bit
//! register; without AVX the same code runs on two SSE2 halves. Every operation is lane-wise, so a
//! lane's result never depends on its neighbours: a pack of instances gives, lane by lane, the bits
//! of each instance integrated alone through the scalar implementations in [`crate::real`], which
//! use the same functions on a splatted pack.

use crate::real::{Mask, Num};
use wide::{f32x16, f32x8, f64x4, f64x8};

/// The pack of `f64` lanes the CPU path uses: 8 lanes where the build targets AVX-512, else 4
/// (AVX2, or two SSE2 halves).
#[cfg(target_feature = "avx512f")]
pub type PackF64 = f64x8;
#[cfg(not(target_feature = "avx512f"))]
pub type PackF64 = f64x4;
/// The pack of `f32` lanes the CPU path uses: 16 lanes with AVX-512, else 8.
#[cfg(target_feature = "avx512f")]
pub type PackF32 = f32x16;
#[cfg(not(target_feature = "avx512f"))]
pub type PackF32 = f32x8;

macro_rules! pack_num {
    ($pack:ty, $t:ty, $lanes:expr) => {
        pack_num!($pack, $t, $lanes, sqrt, abs, exp, ln, ln_1p, tanh);
    };
    ($pack:ty, $t:ty, $lanes:expr, $($f:ident),*) => {
        impl Mask for $pack {
            #[inline(always)]
            fn any(self) -> bool {
                <$pack>::any(self)
            }
            #[inline(always)]
            fn all(self) -> bool {
                <$pack>::all(self)
            }
        }

        impl Num for $pack {
            type Scalar = $t;
            type Mask = $pack;
            const LANES: usize = $lanes;
            #[inline(always)]
            fn splat(x: $t) -> Self {
                <$pack>::splat(x)
            }
            #[inline(always)]
            fn from_lanes(a: &[$t]) -> Self {
                let a: [$t; $lanes] = a[..$lanes].try_into().expect("one value per lane");
                <$pack>::new(a)
            }
            #[inline(always)]
            fn lane(self, i: usize) -> $t {
                self.as_array()[i]
            }
            #[inline(always)]
            fn with_lane(self, i: usize, x: $t) -> Self {
                let mut a = self.to_array();
                a[i] = x;
                <$pack>::new(a)
            }
            #[inline(always)]
            fn bits(m: $pack) -> u32 {
                m.to_bitmask()
            }
            $(
                #[inline(always)]
                fn $f(self) -> Self {
                    <$pack>::$f(self)
                }
            )*
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                <$pack>::sin_cos(self)
            }
            #[inline(always)]
            fn atan2(self, x: Self) -> Self {
                <$pack>::atan2(self, x)
            }
            #[inline(always)]
            fn is_finite(self) -> $pack {
                <$pack>::is_finite(self)
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $pack {
                self.simd_lt(o)
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $pack {
                self.simd_gt(o)
            }
            #[inline(always)]
            fn eq_mask(self, o: Self) -> $pack {
                self.simd_eq(o)
            }
            #[inline(always)]
            fn select(m: $pack, a: Self, b: Self) -> Self {
                m.select(a, b)
            }
        }
    };
}

pack_num!(f64x4, f64, 4);
pack_num!(f64x8, f64, 8);
pack_num!(f32x8, f32, 8);
pack_num!(f32x16, f32, 16);

/// The widest pack (`f32x16`): the size of stack buffers that hold one value per lane.
pub const MAX_LANES: usize = 16;

/// A pack whose lane `i` is `f(i)`.
#[inline(always)]
pub fn from_fn<L: Num>(mut f: impl FnMut(usize) -> L::Scalar) -> L {
    let mut a = [L::Scalar::default(); MAX_LANES];
    for (i, v) in a.iter_mut().take(L::LANES).enumerate() {
        *v = f(i);
    }
    L::from_lanes(&a[..L::LANES])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::Real;

    /// The pack functions lane by lane equal the scalar ones (which go through the same pack), and
    /// both are within a few ulp of the C library's correctly rounded or nearly so results, with
    /// the special values the numerics rely on.
    fn check<L: Num>(ulps: f64, eps: f64, same_as_scalar: bool) {
        let xs: Vec<f64> = (0..4000)
            .map(|i| {
                let u = (i as f64 + 0.5) / 4000.0;
                (u - 0.5) * 60.0 * (u * 7.0).sin().abs().max(0.01)
            })
            .chain([0.0, -0.0, 1e-30, -1e-8, 3e-4, 700.0, -745.0, -1e6, 1e6])
            .collect();
        type F = fn(f64) -> f64;
        let cases: [(&str, F, F); 6] = [
            ("sin", f64::sin, |x| x.clamp(-100.0, 100.0)),
            ("cos", f64::cos, |x| x.clamp(-100.0, 100.0)),
            ("exp", f64::exp, |x| x.clamp(-80.0, 80.0)),
            ("tanh", f64::tanh, |x| x),
            ("ln_1p", f64::ln_1p, |x| (x / 60.0).clamp(-0.9, 1e3)),
            ("sqrt", f64::sqrt, |x| x.abs()),
        ];
        for (name, reference, arg) in cases {
            for chunk in xs.chunks(L::LANES) {
                let a: Vec<f64> = chunk.iter().map(|&x| arg(x)).collect();
                let pack: L = from_fn(|i| L::Scalar::from_f64(a[i.min(a.len() - 1)]));
                let got = match name {
                    "sin" => pack.sin(),
                    "cos" => pack.cos(),
                    "exp" => pack.exp(),
                    "tanh" => pack.tanh(),
                    "ln_1p" => pack.ln_1p(),
                    _ => pack.sqrt(),
                };
                for (i, &x) in a.iter().enumerate() {
                    let xs = L::Scalar::from_f64(x);
                    let scalar = match name {
                        "sin" => xs.sin(),
                        "cos" => xs.cos(),
                        "exp" => xs.exp(),
                        "tanh" => xs.tanh(),
                        "ln_1p" => xs.ln_1p(),
                        _ => xs.sqrt(),
                    };
                    let g = got.lane(i);
                    assert!(
                        !same_as_scalar || g.to_f64().to_bits() == scalar.to_f64().to_bits(),
                        "{name}({x}): pack {g:?} vs scalar {scalar:?}"
                    );
                    let want = reference(xs.to_f64());
                    let err = (g.to_f64() - want).abs();
                    // sin and cos in absolute terms (their zeros), the others relative.
                    let scale = if matches!(name, "sin" | "cos") {
                        1.0
                    } else {
                        want.abs()
                    };
                    assert!(
                        err <= ulps * eps * scale,
                        "{name}({x}) = {g:?}, want {want}"
                    );
                }
            }
        }
        // atan2 on the four quadrants, the axes and the origin.
        for &(y, x) in &[
            (0.0, 0.0),
            (0.0, 1.0),
            (0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.3, -2.0),
            (-0.3, -2.0),
            (-5.0, 1e-3),
            (1e-20, 3.0),
        ] {
            let g = L::Scalar::from_f64(y)
                .atan2(L::Scalar::from_f64(x))
                .to_f64();
            let want = f64::atan2(y, x);
            assert!(
                (g - want).abs() <= 4.0 * eps * want.abs().max(1e-30),
                "atan2({y},{x}) = {g}"
            );
        }
        // Values the numerics rely on.
        assert_eq!(L::Scalar::from_f64(-1e4).exp().to_f64(), 0.0);
        assert_eq!(L::Scalar::from_f64(1e4).exp().to_f64(), f64::INFINITY);
        assert_eq!(L::Scalar::from_f64(60.0).tanh().to_f64(), 1.0);
        assert_eq!(L::Scalar::from_f64(-60.0).tanh().to_f64(), -1.0);
        assert!(!L::Scalar::from_f64(f64::NAN).sin().to_f64().is_finite());
    }

    /// Every pack width is accurate; the widths the CPU path uses ([`PackF64`], [`PackF32`]) give
    /// the scalars' bits.
    #[test]
    fn f64_lanes_match_scalars_and_libm() {
        use std::any::TypeId;
        let chosen = |t: TypeId| t == TypeId::of::<PackF64>();
        check::<f64x4>(4.0, f64::EPSILON, chosen(TypeId::of::<f64x4>()));
        check::<f64x8>(4.0, f64::EPSILON, chosen(TypeId::of::<f64x8>()));
        check::<PackF64>(4.0, f64::EPSILON, true);
    }

    #[test]
    fn f32_lanes_match_scalars_and_libm() {
        use std::any::TypeId;
        let chosen = |t: TypeId| t == TypeId::of::<PackF32>();
        check::<f32x8>(4.0, f32::EPSILON as f64, chosen(TypeId::of::<f32x8>()));
        check::<f32x16>(4.0, f32::EPSILON as f64, chosen(TypeId::of::<f32x16>()));
        check::<PackF32>(4.0, f32::EPSILON as f64, true);
    }

    #[test]
    fn masks_and_select_are_lane_wise() {
        let a = f32x8::new([1.0, -2.0, 0.0, -0.0, 5.0, f32::NAN, -1.0, 3.0]);
        let m = a.lt(f32x8::splat(0.0));
        assert_eq!(<f32x8 as Num>::bits(m), 0b0100_0010);
        let s = a.sign();
        assert_eq!(s.to_array()[..5], [1.0, -1.0, 0.0, 0.0, 1.0]);
        let p: f64x4 = from_fn(|i| i as f64 * 2.0);
        assert_eq!(p.to_array(), [0.0, 2.0, 4.0, 6.0]);
        assert_eq!(p.with_lane(2, -1.0).lane(2), -1.0);
    }
}
