//! The disturbance of eq. 2 against the formulas of `model::disturbance`'s documentation, computed
//! here by code of the test's own: the deterministic part `bias + sum amp sin(freq t + phase)` per
//! channel (scalar and lane by lane in packs, with sinusoids that share a frequency or a phase but
//! not both, and amplitudes that are zero in some lanes only), and the Gauss-Markov recursion
//! `x_0 = sigma n_0`, `x_{k+1} = a x_k + sigma sqrt(1 - a^2) n_{k+1}`, `a = exp(-dt/T)`, with `n_k`
//! the normal of the Threefry words at counter `(sample, 5 step + channel)` on `Stream::Current`.

use auvmc::model::{Disturbance, GaussMarkov, Sine};
use auvmc::real::lanes::{PackF32, PackF64};
use auvmc::rng::{self, Stream};
use auvmc::{Num, Real};

/// A disturbance whose channels exercise the sine sharing: channel 0 has two sinusoids of one
/// frequency and different phases, channel 1 two of one phase and different frequencies, channel 2
/// the first sinusoid of channel 0 again (shared), channel 3 a bias only, channel 4 three terms.
fn varied(scale: f64) -> Disturbance<f64> {
    let mut d = Disturbance::none();
    let s = |amp: f64, freq, phase| Sine {
        amp: amp * scale,
        freq,
        phase,
    };
    d.channels[0].sines = [s(0.5, 1.0, 0.0), s(0.25, 1.0, 0.7), Sine::default()];
    d.channels[1].sines = [s(0.4, 0.3, 0.2), s(0.3, 2.0, 0.2), Sine::default()];
    d.channels[2].sines = [s(0.6, 1.0, 0.0), Sine::default(), Sine::default()];
    d.channels[3].bias = 0.125;
    d.channels[4].bias = -0.05;
    d.channels[4].sines = [s(0.2, 0.5, 1.0), s(0.1, 1.0, 0.7), s(0.3, 0.3, 0.2)];
    d
}

fn by_hand(d: &Disturbance<f64>, t: f64) -> [f64; 5] {
    std::array::from_fn(|k| {
        let c = &d.channels[k];
        c.bias
            + c.sines
                .iter()
                .map(|s| s.amp * (s.freq * t + s.phase).sin())
                .sum::<f64>()
    })
}

#[test]
fn deterministic_part_is_bias_plus_sines_per_channel() {
    let d = varied(1.0);
    for t in [0.0, 0.37, 2.5, 13.0] {
        let got = d.deterministic(t);
        let want = by_hand(&d, t);
        for k in 0..5 {
            assert!(
                (got[k] - want[k]).abs() < 1e-14,
                "t {t}, channel {k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }
}

/// Lanes with other amplitudes, zero in some lanes (the term must add nothing there and still count
/// in the others), and a lane with other phases (the sine must not be shared across it).
fn check_packs<L: Num>(tol: f64) {
    let lanes: Vec<Disturbance<f64>> = (0..L::LANES)
        .map(|i| {
            let mut d = varied(if i % 3 == 1 { 0.0 } else { 1.0 + i as f64 });
            if i == 2 {
                d.channels[0].sines[1].phase = 1.9;
                d.channels[2].sines[0].phase = 0.4;
            }
            d
        })
        .collect();
    let cast: Vec<Disturbance<L::Scalar>> = lanes.iter().map(|d| d.cast()).collect();
    let pack = Disturbance::<L::Scalar>::gather::<L>(|i| &cast[i]);
    for t in [0.0, 0.37, 2.5] {
        let got = pack.deterministic(L::splat(L::Scalar::c(t)));
        for (i, d) in lanes.iter().enumerate() {
            let want = by_hand(d, t);
            for k in 0..5 {
                let g = got[k].lane(i).to_f64();
                assert!(
                    (g - want[k]).abs() <= tol * (1.0 + want[k].abs()),
                    "lane {i}, t {t}, channel {k}: {g} vs {}",
                    want[k]
                );
            }
        }
    }
}

#[test]
fn deterministic_part_in_packs_is_each_lanes_own() {
    check_packs::<PackF64>(1e-13);
    check_packs::<PackF32>(5e-6);
}

#[test]
fn gauss_markov_follows_its_documented_recursion_and_counters() {
    let mut d = Disturbance::none();
    d.channels[1].gm_sigma = 0.3;
    d.channels[1].gm_tau = 2.0;
    d.channels[3].gm_sigma = 0.05;
    d.channels[3].gm_tau = 0.5;
    let (dt, seed, sample) = (0.05f64, 7u64, 3u32);
    let n = |step: u32, ch: u32| -> f64 {
        rng::normal(rng::words(seed, Stream::Current, sample, 5 * step + ch))
    };
    let mut gm = GaussMarkov::<f64>::new(&d, dt, seed, sample);
    let mut want = [0.0f64; 5];
    for k in [1, 3] {
        want[k] = d.channels[k].gm_sigma * n(0, k as u32);
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-14 * (1.0 + b.abs());
    assert!(want.iter().zip(&gm.x).all(|(w, x)| close(*x, *w)));
    for step in 0..60u32 {
        gm.advance(step);
        for (k, w) in want.iter_mut().enumerate() {
            let c = &d.channels[k];
            if c.gm_sigma != 0.0 {
                let a = (-dt / c.gm_tau).exp();
                *w = a * *w + c.gm_sigma * (1.0 - a * a).sqrt() * n(step + 1, k as u32);
            }
        }
        for (k, (x, w)) in gm.x.iter().zip(&want).enumerate() {
            assert!(close(*x, *w), "step {}, channel {k}: {x} vs {w}", step + 1);
        }
    }
    assert_eq!((gm.x[0], gm.x[2], gm.x[4]), (0.0, 0.0, 0.0));
}

/// The trace's disturbance column at step point `k` is what the plant receives there: the
/// deterministic part at `t_k = k dt` plus the Gauss-Markov state of step `k`, both recomputed here
/// from the documented formulas (the recursion and its counters as above).
#[test]
fn the_trace_disturbance_is_the_deterministic_part_plus_the_gauss_markov_state() {
    let setup = crate::cases::with_horizon(auvmc::scenario::paper_setup("tblf"), 2.0);
    let mut inst = auvmc::scenario::paper_instance();
    inst.sample = 5;
    let mut d = varied(0.2);
    d.channels[0].gm_sigma = 0.1;
    d.channels[0].gm_tau = 1.5;
    d.channels[4].gm_sigma = 0.02;
    d.channels[4].gm_tau = 0.4;
    inst.disturbance = d;
    let (out, rows) = auvmc::sim::simulate(&setup, &inst, Some(1));
    let rows = rows.unwrap();
    assert_eq!(out.status, auvmc::sim::Status::Ok, "{out:?}");
    assert_eq!(rows.len() as u32, setup.steps + 1);
    let (dt, seed) = (setup.dt, setup.seed);
    let n = |step: u32, ch: u32| -> f64 {
        rng::normal(rng::words(
            seed,
            Stream::Current,
            inst.sample,
            5 * step + ch,
        ))
    };
    let mut gm: [f64; 5] = std::array::from_fn(|c| d.channels[c].gm_sigma * n(0, c as u32));
    for (k, row) in rows.iter().enumerate() {
        if k > 0 {
            for (c, g) in gm.iter_mut().enumerate() {
                let ch = &d.channels[c];
                if ch.gm_sigma != 0.0 {
                    let a = (-dt / ch.gm_tau).exp();
                    *g = a * *g + ch.gm_sigma * (1.0 - a * a).sqrt() * n(k as u32, c as u32);
                }
            }
        }
        let t = k as f64 * dt;
        assert_eq!(row.t, t);
        let det = by_hand(&d, t);
        for c in 0..5 {
            let want = det[c] + gm[c];
            assert!(
                (row.disturbance[c] - want).abs() <= 1e-13 * (1.0 + want.abs()),
                "step {k}, channel {c}: {} vs {want}",
                row.disturbance[c]
            );
        }
    }
    assert!(gm[0] != 0.0 && gm[4] != 0.0);
}
