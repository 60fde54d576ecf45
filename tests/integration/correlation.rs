//! Correlated uncertainty (`[[correlation]]`, issue 36): the Gaussian copula gives each pair its
//! requested Spearman correlation within the sampling error, keeps every marginal (KS test, and
//! one draw per stratum in a Latin hypercube), changes nothing without a block or with the
//! identity, keeps sample `i` reproducible alone (and shards byte-identical), refuses Sobol', and
//! rejects bad matrices at their line and column.

use auvmc::analysis::run::{run_study, RunOptions};
use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::output::shard::Shard;
use auvmc::stats::sensitivity::spearman;
use auvmc::study::correlation::normal_to_spearman;
use auvmc::study::{normal_cdf, parse_study, Distribution, ErrorKind, Study};
use std::path::{Path, PathBuf};

/// Two blocks over five non-normal marginals (uniform, log-normal, truncated normal, uniform_pct)
/// and one independent normal; the Spearman block lists its quantities out of study order.
fn study_text(design: &str, samples: u32, blocks: bool) -> String {
    let mut t = format!(
        "[study]\nseed = 5\nsamples = {samples}\ndesign = \"{design}\"\nhorizon_s = 0.5\n\n\
         [vehicle]\nm55 = 2.0\n\n\
         [uncertainty]\n\
         \"initial.x\" = {{ dist = \"uniform\", low = 14.0, high = 16.0 }}\n\
         \"initial.y\" = {{ dist = \"normal\", std = 0.5 }}\n\
         \"vehicle.m11\" = {{ dist = \"log_normal\", sigma = 0.1 }}\n\
         \"vehicle.m55\" = {{ dist = \"truncated_normal\", std = 0.4, low = 1.5, high = 3.0 }}\n\
         \"vehicle.m66\" = {{ dist = \"uniform_pct\", pct = 20 }}\n\
         \"vehicle.d11\" = {{ dist = \"log_normal\", sigma = 0.3 }}\n"
    );
    if blocks {
        t.push_str(
            "\n[[correlation]]\n\
             quantities = [\"initial.x\", \"vehicle.m11\", \"vehicle.m55\"]\n\
             matrix = [[1.0, 0.7, -0.2], [0.7, 1.0, -0.4], [-0.2, -0.4, 1.0]]\n\n\
             [[correlation]]\n\
             kind = \"normal_scores\"\n\
             quantities = [\"vehicle.m66\", \"vehicle.d11\"]\n\
             matrix = [[1.0, -0.6], [-0.6, 1.0]]\n",
        );
    }
    t
}

fn parse(text: &str) -> Study {
    parse_study(text, "corr.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn index(s: &Study, name: &str) -> usize {
    s.quantities.iter().position(|q| q.name == name).unwrap()
}

/// Every quantity's values over samples `1..samples`.
fn columns(s: &Study) -> Vec<Vec<f64>> {
    let sampler = s.sampler();
    let mut cols = vec![Vec::new(); s.quantities.len()];
    for i in 1..s.samples {
        for (c, v) in cols.iter_mut().zip(sampler.draw(s, i).values) {
            c.push(v);
        }
    }
    cols
}

/// The CDF of `dist`, in closed form.
fn cdf(dist: &Distribution, nominal: f64, x: f64) -> f64 {
    match *dist {
        Distribution::Uniform { low, high } => ((x - low) / (high - low)).clamp(0.0, 1.0),
        Distribution::UniformPct { pct } => {
            let h = nominal.abs() * pct / 100.0;
            ((x - (nominal - h)) / (2.0 * h)).clamp(0.0, 1.0)
        }
        Distribution::Normal { mean, std } => normal_cdf((x - mean) / std),
        Distribution::LogNormal { mu, sigma } => normal_cdf((x.ln() - mu) / sigma),
        Distribution::TruncatedNormal {
            mean,
            std,
            low,
            high,
        } => {
            let (a, b) = (
                normal_cdf((low - mean) / std),
                normal_cdf((high - mean) / std),
            );
            ((normal_cdf((x - mean) / std) - a) / (b - a)).clamp(0.0, 1.0)
        }
        Distribution::Fixed { .. } => unreachable!("no fixed quantity here"),
    }
}

/// The Kolmogorov-Smirnov statistic `sup |F_n - F|` of `xs` against `f`.
fn ks(xs: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    v.iter()
        .enumerate()
        .map(|(k, &x)| {
            let fx = f(x);
            (fx - k as f64 / n)
                .abs()
                .max((((k + 1) as f64) / n - fx).abs())
        })
        .fold(0.0, f64::max)
}

/// With N = 20000 draws, each pair's sample Spearman is within its sampling error of the
/// requested value: `|atanh(rho_hat) - atanh(rho)| < 4 sqrt(1.06 / (N - 3))` (the variance of
/// Fisher's z of Spearman's rho is about 1.06 / (N - 3), Fieller, Hartley and Pearson 1957: a
/// 4-sigma bound, 0.029 in z, 0.015 in rho at rho = 0.7). The normal-score block's target is
/// `(6/pi) asin(r/2)`; the independent quantity stays uncorrelated within the same bound. Both
/// designs, non-normal marginals. Each marginal passes a KS test at level 0.001 (critical value
/// 1.9495 / sqrt(N)), and in the Latin hypercube every quantity has one draw per stratum.
#[test]
fn pairs_get_their_spearman_and_marginals_stay_exact() {
    let n = 20_000usize;
    let bound = 4.0 * (1.06 / (n as f64 - 3.0)).sqrt();
    let ks_crit = 1.9495 / (n as f64).sqrt();
    for design in ["monte_carlo", "latin_hypercube"] {
        let s = parse(&study_text(design, n as u32 + 1, true));
        let cols = columns(&s);
        let col = |name: &str| -> Vec<Option<f64>> {
            cols[index(&s, name)].iter().map(|&v| Some(v)).collect()
        };
        let r_ns = normal_to_spearman(-0.6);
        for (a, b, want) in [
            ("initial.x", "vehicle.m11", 0.7),
            ("initial.x", "vehicle.m55", -0.2),
            ("vehicle.m11", "vehicle.m55", -0.4),
            ("vehicle.m66", "vehicle.d11", r_ns),
            ("initial.y", "initial.x", 0.0),
            ("initial.y", "vehicle.m66", 0.0),
            ("vehicle.m11", "vehicle.d11", 0.0),
        ] {
            let (got, pairs) = spearman(&col(a), &col(b));
            let got = got.unwrap();
            assert_eq!(pairs as usize, n);
            let dz = (got.atanh() - f64::atanh(want)).abs();
            assert!(
                dz < bound,
                "{design} {a}-{b}: Spearman {got:.4}, requested {want:.4} (|dz| = {dz:.4} >= {bound:.4})"
            );
        }
        let sampler = s.sampler();
        for (q, quantity) in s.quantities.iter().enumerate() {
            let d = ks(&cols[q], |x| cdf(&quantity.dist, quantity.nominal, x));
            assert!(
                d < ks_crit,
                "{design} {}: KS D = {d:.5} >= {ks_crit:.5}",
                quantity.name
            );
            if design == "latin_hypercube" {
                let m = n as u32;
                let mut seen = vec![false; n];
                for i in 1..=m {
                    let u = sampler.unit(i, q);
                    let k = sampler.stratum(q, i - 1);
                    assert!(u > k as f64 / n as f64 && u < (k + 1) as f64 / n as f64);
                    assert!(!seen[k as usize], "{}: stratum {k} twice", quantity.name);
                    seen[k as usize] = true;
                    assert_eq!(
                        cols[q][i as usize - 1],
                        quantity.dist.quantile(quantity.nominal, u)
                    );
                }
            }
        }
    }
}

/// Without a block, or with the identity, every draw is today's bit for bit; with a block, the
/// quantities in no block and the first member (in study order) of a Monte Carlo block keep theirs.
#[test]
fn identity_blocks_and_unblocked_quantities_draw_as_before() {
    for design in ["monte_carlo", "latin_hypercube"] {
        let plain = parse(&study_text(design, 300, false));
        let identity = parse(&format!(
            "{}\n[[correlation]]\nquantities = [\"vehicle.m11\", \"initial.x\", \"vehicle.d11\"]\n\
             matrix = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
            study_text(design, 300, false)
        ));
        let blocked = parse(&study_text(design, 300, true));
        assert_eq!(identity.correlations.len(), 1);
        let bits = |s: &Study| -> Vec<Vec<u64>> {
            columns(s)
                .iter()
                .map(|c| c.iter().map(|v| v.to_bits()).collect())
                .collect()
        };
        let (a, b, c) = (bits(&plain), bits(&identity), bits(&blocked));
        assert_eq!(a, b, "{design}: the identity block changed a draw");
        assert_eq!(
            a[index(&plain, "initial.y")],
            c[index(&blocked, "initial.y")],
            "{design}"
        );
        // The first member in study order of each block: vehicle.m11 (id 0) and vehicle.m66.
        for first in ["vehicle.m11", "vehicle.m66"] {
            assert_eq!(
                a[index(&plain, first)],
                c[index(&blocked, first)],
                "{design} {first}"
            );
        }
        for other in ["initial.x", "vehicle.m55", "vehicle.d11"] {
            assert_ne!(
                a[index(&plain, other)],
                c[index(&blocked, other)],
                "{design} {other}"
            );
        }
    }
}

/// Sample `i` drawn by a fresh sampler, alone, equals sample `i` of the full design, and the
/// resolved study (which writes the blocks) reads back to the same study and the same draws.
#[test]
fn sample_alone_equals_the_full_design_and_the_resolved_study() {
    for design in ["monte_carlo", "latin_hypercube"] {
        let s = parse(&study_text(design, 400, true));
        let full = s.sampler();
        let all: Vec<_> = (0..400).map(|i| full.draw(&s, i)).collect();
        for i in [399u32, 1, 200, 0, 57] {
            assert_eq!(s.sampler().draw(&s, i), all[i as usize], "{design} {i}");
        }
        let text = s.resolved_toml();
        assert!(text.contains("[[correlation]]") && text.contains("kind = \"normal_scores\""));
        let back = parse_study(&text, "corr.toml").unwrap();
        assert_eq!(back, s, "{design}");
        let again = back.sampler();
        for i in [1u32, 399] {
            assert_eq!(again.draw(&back, i), all[i as usize]);
        }
    }
    // A study without blocks writes none.
    assert!(!parse(&study_text("monte_carlo", 10, false))
        .resolved_toml()
        .contains("correlation"));
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "auvmc-correlation-{tag}-{}-{}",
        std::process::id(),
        auvmc::output::utc_stamp()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_into(study: &Study, out: &Path, batch: u32, shard: Option<Shard>) {
    let r = run_study(
        study,
        &CpuBackend::new(Precision::F64),
        &RunOptions {
            out: Some(out.to_path_buf()),
            batch_size: batch,
            shard,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!r.interrupted);
}

/// A correlated Latin hypercube cut into 3 shards and merged gives one machine's Parquet bytes;
/// the report's "What was varied" lists every pair of the blocks.
#[test]
fn correlated_shards_merge_byte_identical_and_the_report_lists_the_pairs() {
    let d = temp("shards");
    let study = parse(&study_text("latin_hypercube", 20, true));
    let single = d.join("single");
    run_into(&study, &single, 4096, None);
    let dirs: Vec<PathBuf> = (0..3)
        .map(|k| {
            let dir = d.join(format!("shard{k}"));
            run_into(&study, &dir, 2 + k, Some(Shard::new(k, 3).unwrap()));
            dir
        })
        .collect();
    let merged = d.join("merged");
    auvmc::analysis::merge::merge(
        &merged,
        &dirs,
        vec!["test".into()],
        &auvmc::backend::cpu_backend(None),
    )
    .unwrap();
    for f in ["samples.parquet", "summary.parquet", "sensitivity.parquet"] {
        let (x, y) = (
            std::fs::read(single.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs");
    }
    let html = std::fs::read_to_string(single.join("report.html")).unwrap();
    assert!(html.contains("drawn Spearman"));
    for pair in [
        "<code>initial.x</code> – <code>vehicle.m11</code>",
        "<code>vehicle.m66</code> – <code>vehicle.d11</code>",
    ] {
        assert!(html.contains(pair), "{pair} missing from the report");
    }
    let _ = std::fs::remove_dir_all(d);
}

/// Sobol' indices assume independent inputs: `method = "sobol"` with a correlated block is a study
/// error at the method, and `Study::independent_inputs` refuses the study for `auvmc sobol`; an
/// identity block is independent.
#[test]
fn sobol_is_refused_with_correlated_inputs() {
    let text = format!(
        "{}\n[sensitivity]\nmethod = \"sobol\"\n",
        study_text("monte_carlo", 10, true)
    );
    let e = parse_study(&text, "corr.toml").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Invalid);
    assert!(e.message().contains("independent inputs"), "{e}");
    assert_eq!(e.line(), Some(text.lines().count()));
    assert!(e.hint().unwrap().contains("spearman"));
    let s = parse(&study_text("monte_carlo", 10, true));
    let e = s.independent_inputs().unwrap_err();
    assert!(e.message().contains("Sobol'"), "{e}");
    assert!(parse(&study_text("monte_carlo", 10, false))
        .independent_inputs()
        .is_ok());
    let identity = format!(
        "{}\n[[correlation]]\nquantities = [\"vehicle.m11\", \"initial.x\"]\n\
         matrix = [[1.0, 0.0], [0.0, 1.0]]\n[sensitivity]\nmethod = \"sobol\"\n",
        study_text("monte_carlo", 10, false)
    );
    assert!(parse(&identity).independent_inputs().is_ok());
}

/// Every bad block exits with its kind, the line and column of the offending entry and a hint.
#[test]
fn bad_blocks_are_errors_at_their_entry() {
    let base = study_text("monte_carlo", 10, false);
    let q2 = "quantities = [\"vehicle.m11\", \"initial.x\"]";
    let cases: [(&str, &str, ErrorKind, &str, &str); 10] = [
        (
            "not square",
            "matrix = [[1.0, 0.5], [0.5]]",
            ErrorKind::Invalid,
            "[0.5]]",
            "not square",
        ),
        (
            "one row",
            "matrix = [[1.0, 0.5]]",
            ErrorKind::Invalid,
            "[[1.0, 0.5]]",
            "1 rows for 2",
        ),
        (
            "asymmetric",
            "matrix = [[1.0, 0.5], [0.4, 1.0]]",
            ErrorKind::Invalid,
            "0.5]",
            "not symmetric",
        ),
        (
            "diagonal",
            "matrix = [[1.0, 0.5], [0.5, 0.9]]",
            ErrorKind::Invalid,
            "0.9]",
            "diagonal must be 1",
        ),
        (
            "range",
            "matrix = [[1.0, -1.5], [-1.5, 1.0]]",
            ErrorKind::Invalid,
            "-1.5]",
            "outside [-1, 1]",
        ),
        (
            "kind",
            "kind = \"pearson\"\nmatrix = [[1.0, 0.5], [0.5, 1.0]]",
            ErrorKind::UnknownName,
            "\"pearson\"",
            "pearson",
        ),
        (
            "perfect",
            "matrix = [[1.0, 1.0], [1.0, 1.0]]",
            ErrorKind::Invalid,
            "[[1.0, 1.0]",
            "not positive definite",
        ),
        (
            "name",
            "",
            ErrorKind::UnknownName,
            "\"vehicle.m12\"",
            "vehicle.m12",
        ),
        (
            "not uncertain",
            "",
            ErrorKind::UnknownName,
            "\"vehicle.m22\"",
            "vehicle.m22",
        ),
        (
            "twice",
            "",
            ErrorKind::Duplicate,
            "\"vehicle.m11\"]",
            "two correlation blocks",
        ),
    ];
    for (what, body, kind, at, says) in cases {
        let block = match what {
            "name" => "quantities = [\"vehicle.m11\", \"vehicle.m12\"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]".to_string(),
            "not uncertain" => "quantities = [\"vehicle.m11\", \"vehicle.m22\"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]".to_string(),
            "twice" => format!("{q2}\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\n\n[[correlation]]\nquantities = [\"vehicle.d11\", \"vehicle.m11\"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]"),
            _ => format!("{q2}\n{body}"),
        };
        let text = format!("{base}\n[[correlation]]\n{block}\n");
        let e = parse_study(&text, "corr.toml").unwrap_err();
        assert_eq!(e.kind(), kind, "{what}: {e}");
        assert!(e.message().contains(says), "{what}: {e}");
        assert!(e.hint().is_some(), "{what}: {e}");
        let off = text.rfind(at).unwrap();
        let (line, col) = auvmc::study::error::line_col(&text, off);
        assert_eq!(
            (e.line(), e.column()),
            (Some(line), Some(col)),
            "{what}: {e}"
        );
    }
    // Not positive definite: by how much, and the nearest valid matrix as a hint, not applied.
    let text = format!(
        "{base}\n[[correlation]]\nkind = \"normal_scores\"\n\
         quantities = [\"vehicle.m11\", \"initial.x\", \"vehicle.d11\"]\n\
         matrix = [[1.0, 0.9, -0.9], [0.9, 1.0, 0.9], [-0.9, 0.9, 1.0]]\n"
    );
    let e = parse_study(&text, "corr.toml").unwrap_err();
    // The eigenvalues of this matrix are 1.9, 1.9 and -0.8.
    assert!(
        e.message().contains("smallest eigenvalue is -0.8000"),
        "{e}"
    );
    assert!(
        e.hint()
            .unwrap()
            .contains("nearest valid matrix (not applied) is matrix = [[1.0, "),
        "{e}"
    );
    // A fixed quantity has no correlation.
    let text = format!(
        "{base}\"vehicle.d22\" = {{ dist = \"fixed\" }}\n\n[[correlation]]\n\
         quantities = [\"vehicle.m11\", \"vehicle.d22\"]\nmatrix = [[1.0, 0.5], [0.5, 1.0]]\n"
    );
    let e = parse_study(&text, "corr.toml").unwrap_err();
    assert!(e.message().contains("is fixed"), "{e}");
    let off = text.rfind("\"vehicle.d22\"]").unwrap();
    assert_eq!(e.line(), Some(auvmc::study::error::line_col(&text, off).0));
}
