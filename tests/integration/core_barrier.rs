//! The three barrier functions against their closed forms at points where those are known by
//! hand, and against the textbook formulas (libm, no series) elsewhere, both branches of the
//! near-zero series included (tan: `a^2 < 2.5e-5`, i.e. `z/b < 0.0564`; log: `(z/b)^2 < 1e-3`).

use auvmc::control::Barrier;
use std::f64::consts::{FRAC_PI_2, PI};

fn rel(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1e-300 + a.abs().max(b.abs()))
}

/// `(V, Vz, Vb)` from the definitions: tan `V = b^2/pi tan(pi z^2/(2 b^2))`, log
/// `V = ln(b^2/(b^2 - z^2))/2`, quadratic `V = z^2/2`.
fn textbook(barrier: Barrier, z: f64, b: f64) -> (f64, f64, f64) {
    match barrier {
        Barrier::Tan => {
            let a = FRAC_PI_2 * z * z / (b * b);
            let sec2 = 1.0 / (a.cos() * a.cos());
            (
                b * b / PI * a.tan(),
                z * sec2,
                2.0 * b / PI * a.tan() - z * z / b * sec2,
            )
        }
        Barrier::Log => {
            let s = z * z / (b * b);
            (
                -0.5 * (-s).ln_1p(),
                z / (b * b - z * z),
                // 1/b - b/(b^2 - z^2), without the cancellation.
                -z * z / (b * (b * b - z * z)),
            )
        }
        Barrier::Quadratic => (z * z / 2.0, z, 0.0),
    }
}

#[test]
fn barriers_equal_their_closed_forms_at_hand_computed_points() {
    let b = 2.0f64;
    // z/b = 1/sqrt(2): the tan barrier's angle is pi/4 (tan 1, sec^2 2), the log barrier's
    // b^2 - z^2 = b^2/2.
    let z = b / 2f64.sqrt();
    let cases = [
        (Barrier::Tan, (b * b / PI, 2.0 * z, 2.0 * b / PI - b)),
        (Barrier::Log, (0.5 * 2f64.ln(), 2.0 * z / (b * b), -1.0 / b)),
        (Barrier::Quadratic, (z * z / 2.0, z, 0.0)),
    ];
    for (barrier, (v, vz, vb)) in cases {
        let e = barrier.eval(z, b);
        assert!(rel(e.v, v, 1e-14), "{barrier:?} V: {} vs {v}", e.v);
        assert!(rel(e.vz, vz, 1e-14), "{barrier:?} Vz: {} vs {vz}", e.vz);
        assert!(
            rel(e.vb, vb, 1e-14) || (vb == 0.0 && e.vb == 0.0),
            "{barrier:?} Vb: {} vs {vb}",
            e.vb
        );
        assert!(rel(e.v_over_vz, v / vz, 1e-14), "{barrier:?} V/Vz");
        assert!(
            rel(e.v34_over_vz, v.powf(0.75) / vz, 1e-14),
            "{barrier:?} V^3/4/Vz"
        );
        assert!(
            rel(e.vb_over_vz, vb / vz, 1e-14) || vb == 0.0,
            "{barrier:?} Vb/Vz"
        );
        assert!(!e.breached);
        // V is even in z, Vz odd.
        let m = barrier.eval(-z, b);
        assert_eq!((m.v, m.vz), (e.v, -e.vz), "{barrier:?} symmetry");
    }
    // z/b = sqrt(2/3): angle pi/3, tan sqrt(3), sec^2 4.
    let z = b * (2.0f64 / 3.0).sqrt();
    let e = Barrier::Tan.eval(z, b);
    assert!(rel(e.v, b * b / PI * 3f64.sqrt(), 1e-14));
    assert!(rel(e.vz, 4.0 * z, 1e-14));
    // The log barrier at z/b = sqrt(3)/2: b^2 - z^2 = b^2/4, V = ln 2.
    let z = b * 3f64.sqrt() / 2.0;
    let e = Barrier::Log.eval(z, b);
    assert!(rel(e.v, 2f64.ln(), 1e-14));
    assert!(rel(e.vz, 4.0 * z / (b * b), 1e-14));
    assert!(rel(e.vb, 1.0 / b - 4.0 / b, 1e-14));
}

/// Over a range of `z/b` that crosses the series thresholds (tan: `a^2 < 2.5e-5`, log:
/// `s < 1e-3`), in f64 and f32.
#[test]
fn barriers_equal_the_textbook_formulas_on_both_sides_of_their_series() {
    for barrier in [Barrier::Tan, Barrier::Log, Barrier::Quadratic] {
        for &b in &[0.05f64, 1.0, 15.0] {
            for &r in &[
                1e-6, 1e-4, 2e-3, 0.01, 0.0316, 0.0317, 0.0563, 0.0565, 0.1, 0.5, 0.9, 0.99,
            ] {
                for sign in [1.0, -1.0] {
                    let z = sign * r * b;
                    let (v, vz, vb) = textbook(barrier, z, b);
                    let e = barrier.eval(z, b);
                    let what = format!("{barrier:?} at z/b = {}, b = {b}", sign * r);
                    assert!(rel(e.v, v, 1e-12), "{what}: V {} vs {v}", e.v);
                    assert!(rel(e.vz, vz, 1e-12), "{what}: Vz {} vs {vz}", e.vz);
                    // The tan barrier's textbook Vb is a difference of nearly equal terms for
                    // small z/b: compared where it keeps 1e-9.
                    let vb_usable = !(barrier == Barrier::Tan && r < 0.1);
                    if vb_usable {
                        assert!(
                            rel(e.vb, vb, 1e-9) || vb == e.vb,
                            "{what}: Vb {} vs {vb}",
                            e.vb
                        );
                    }
                    assert!(
                        rel(e.v_over_vz, v / vz, 1e-10),
                        "{what}: V/Vz {} vs {}",
                        e.v_over_vz,
                        v / vz
                    );
                    assert!(
                        rel(e.v34_over_vz, v.powf(0.75) / vz, 1e-10),
                        "{what}: V^3/4/Vz {} vs {}",
                        e.v34_over_vz,
                        v.powf(0.75) / vz
                    );
                    if vb != 0.0 && vb_usable {
                        assert!(
                            rel(e.vb_over_vz, vb / vz, 1e-9),
                            "{what}: Vb/Vz {} vs {}",
                            e.vb_over_vz,
                            vb / vz
                        );
                    }
                    let e32 = barrier.eval(z as f32, b as f32);
                    assert!(rel(e32.v_over_vz as f64, v / vz, 2e-5), "{what} f32: V/Vz");
                    assert!(
                        rel(e32.v34_over_vz as f64, v.powf(0.75) / vz, 2e-5),
                        "{what} f32: V^3/4/Vz"
                    );
                    assert!(!e.breached && !e32.breached, "{what}");
                }
            }
        }
    }
    // Breach exactly at and past |z| = b for the constraining barriers only.
    for barrier in [Barrier::Tan, Barrier::Log, Barrier::Quadratic] {
        for z in [1.0f64, -1.0, 1.0 + 1e-12, 7.0, f64::NAN] {
            assert_eq!(
                barrier.eval(z, 1.0).breached,
                barrier.constrains(),
                "{barrier:?} at {z}"
            );
        }
        assert!(!barrier.eval(1.0 - 1e-12, 1.0f64).breached);
    }
}
