//! Sobol' indices (`auvmc::stats::sobol`): the Saltelli design and Jansen's estimators against
//! functions with known indices (pure arithmetic, no simulation).

use auvmc::stats::sobol::{estimate, jansen, Saltelli};
use std::f64::consts::PI;

/// Outputs of `f` over the design of `n_base` rows.
fn outputs(n_base: u64, d: usize, seed: u64, f: impl Fn(&[f64]) -> f64) -> (Saltelli, Vec<f64>) {
    let s = Saltelli::new(n_base, d, seed).unwrap();
    let y = s.points().iter().map(|u| f(u)).collect();
    (s, y)
}

fn ishigami(u: &[f64]) -> f64 {
    let x: Vec<f64> = u.iter().map(|v| -PI + 2.0 * PI * v).collect();
    let (a, b) = (7.0, 0.1);
    x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
}

#[test]
fn ishigami_indices_within_0_01_at_2_14() {
    let (s, y) = outputs(1 << 14, 3, 1, ishigami);
    let idx = jansen(&y, s.n_base as usize, 3).unwrap();
    let s1 = [0.3139, 0.4424, 0.0];
    let st = [0.5576, 0.4424, 0.2437];
    for i in 0..3 {
        assert!((idx.s1[i] - s1[i]).abs() < 0.01, "S1[{i}] = {}", idx.s1[i]);
        assert!((idx.st[i] - st[i]).abs() < 0.01, "ST[{i}] = {}", idx.st[i]);
    }
    eprintln!("ishigami S1 {:?} ST {:?}", idx.s1, idx.st);
    // Intervals hold the estimate; the first half agrees to 0.03.
    let est = estimate(&y, s.n_base as usize, 3, 100, 0.95, 3).unwrap();
    for (i, e) in est.iter().enumerate() {
        assert!(e.s1_lo <= e.s1 && e.s1 <= e.s1_hi, "{e:?}");
        assert!(e.st_lo <= e.st && e.st <= e.st_hi, "{e:?}");
        assert!(e.st_hi - e.st_lo < 0.1, "{e:?}");
        assert!((e.s1_half.unwrap() - s1[i]).abs() < 0.03, "{e:?}");
        assert!((e.st_half.unwrap() - st[i]).abs() < 0.03, "{e:?}");
    }
}

#[test]
fn g_function_indices_match_the_closed_form() {
    let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0];
    let g = |u: &[f64]| {
        u.iter()
            .zip(a)
            .map(|(x, ai)| ((4.0 * x - 2.0).abs() + ai) / (1.0 + ai))
            .product::<f64>()
    };
    let vi: Vec<f64> = a
        .iter()
        .map(|ai| 1.0 / (3.0 * (1.0 + ai) * (1.0 + ai)))
        .collect();
    let v = vi.iter().map(|x| 1.0 + x).product::<f64>() - 1.0;
    let (s, y) = outputs(1 << 14, 6, 2, g);
    let idx = jansen(&y, s.n_base as usize, 6).unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        let s1 = vi[i] / v;
        let st = vi[i]
            * vi.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, x)| 1.0 + x)
                .product::<f64>()
            / v;
        worst = worst
            .max((idx.s1[i] - s1).abs())
            .max((idx.st[i] - st).abs());
        assert!(
            (idx.s1[i] - s1).abs() < 0.01,
            "S1[{i}] = {} vs {s1}",
            idx.s1[i]
        );
        assert!(
            (idx.st[i] - st).abs() < 0.01,
            "ST[{i}] = {} vs {st}",
            idx.st[i]
        );
    }
    eprintln!("G-function worst error {worst}");
}

#[test]
fn a_constant_output_has_no_indices_and_an_indicator_has_them() {
    let (s, y) = outputs(64, 2, 1, |_| 1.0);
    assert!(jansen(&y, s.n_base as usize, 2).is_none());
    // A failure indicator (1 when x0 > 0.8): only x0 matters.
    let (s, y) = outputs(1 << 12, 2, 1, |u| f64::from(u8::from(u[0] > 0.8)));
    let idx = jansen(&y, s.n_base as usize, 2).unwrap();
    assert!(
        (idx.s1[0] - 1.0).abs() < 0.02 && idx.st[1].abs() < 1e-12,
        "{idx:?}"
    );
}
