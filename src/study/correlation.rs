//! Correlated uncertain quantities (`[[correlation]]`): a Gaussian copula on the sampler's
//! probabilities, and the numerics it needs (the Spearman to normal-score conversion, Cholesky
//! factors, the smallest eigenvalue, the nearest valid correlation matrix of a hint).
//!
//! A block names quantities `q_1 .. q_k` of `[uncertainty]` and a `k x k` matrix. With
//! `kind = "spearman"` the matrix holds the rank correlations wanted and the copula uses the
//! normal-score correlations `r = 2 sin(pi rho / 6)` (the Spearman correlation of a bivariate
//! normal with correlation `r` is `(6 / pi) asin(r / 2)`); with `kind = "normal_scores"` the matrix
//! is `R` itself. Each quantity keeps exactly its marginal distribution: the copula only changes
//! which probability `u` in (0, 1) each sample hands to the quantity's inverse CDF
//! ([`super::sampler`] documents both designs).

use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;

/// What a `[[correlation]]` matrix holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorrelationKind {
    /// Spearman rank correlations (the default).
    #[default]
    Spearman,
    /// Correlations of the normal scores `Phi^-1(u)` (the Gaussian copula's own parameter).
    NormalScores,
}

impl CorrelationKind {
    pub fn name(self) -> &'static str {
        match self {
            CorrelationKind::Spearman => "spearman",
            CorrelationKind::NormalScores => "normal_scores",
        }
    }
}

/// One `[[correlation]]` block, as written (quantity names, the matrix in that order, its kind).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Correlation {
    pub quantities: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
    pub kind: CorrelationKind,
}

impl Correlation {
    /// The normal-score correlation matrix the copula uses (diagonal exactly 1).
    pub fn normal_scores(&self) -> Vec<Vec<f64>> {
        self.matrix
            .iter()
            .enumerate()
            .map(|(i, row)| {
                row.iter()
                    .enumerate()
                    .map(|(j, &x)| {
                        if i == j {
                            1.0
                        } else {
                            match self.kind {
                                CorrelationKind::Spearman => spearman_to_normal(x),
                                CorrelationKind::NormalScores => x,
                            }
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// Whether the matrix is the identity: the block leaves every draw as it is.
    pub fn is_identity(&self) -> bool {
        self.matrix.iter().enumerate().all(|(i, row)| {
            row.iter()
                .enumerate()
                .all(|(j, &x)| x == if i == j { 1.0 } else { 0.0 })
        })
    }
}

/// The normal-score correlation `r = 2 sin(pi rho / 6)` whose Gaussian copula has Spearman `rho`.
pub fn spearman_to_normal(rho: f64) -> f64 {
    2.0 * (PI * rho / 6.0).sin()
}

/// The Spearman correlation `(6 / pi) asin(r / 2)` of a Gaussian copula with correlation `r`.
pub fn normal_to_spearman(r: f64) -> f64 {
    6.0 / PI * (r / 2.0).asin()
}

fn to_dmatrix(m: &[Vec<f64>]) -> DMatrix<f64> {
    let k = m.len();
    DMatrix::from_fn(k, k, |i, j| m[i][j])
}

/// The smallest eigenvalue of the symmetric matrix `m`.
pub fn smallest_eigenvalue(m: &[Vec<f64>]) -> f64 {
    if m.is_empty() {
        return f64::INFINITY;
    }
    to_dmatrix(m)
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// The smallest eigenvalue a matrix needs to count as positive definite here.
pub const MIN_EIGENVALUE: f64 = 1e-10;

/// The lower Cholesky factor `L` (`m = L L^T`), row-major `k x k`, or `None` when `m` is not
/// positive definite.
pub fn cholesky(m: &[Vec<f64>]) -> Option<Vec<f64>> {
    let k = m.len();
    let l = to_dmatrix(m).cholesky()?.l();
    Some((0..k * k).map(|n| l[(n / k, n % k)]).collect())
}

/// The correlation matrix nearest to `m` in the Frobenius norm among those with every eigenvalue
/// at least `floor` (Higham's alternating projections with Dykstra's correction, N. J. Higham,
/// "Computing the nearest correlation matrix", IMA J. Numer. Anal. 22, 2002), then scaled back to
/// a unit diagonal.
pub fn nearest_correlation(m: &[Vec<f64>], floor: f64) -> Vec<Vec<f64>> {
    let k = m.len();
    let clip = |x: &DMatrix<f64>| {
        let e = SymmetricEigen::new(x.clone());
        let d = e.eigenvalues.map(|l| l.max(floor));
        &e.eigenvectors * DMatrix::from_diagonal(&d) * e.eigenvectors.transpose()
    };
    let mut y = to_dmatrix(m);
    let mut ds = DMatrix::zeros(k, k);
    for _ in 0..500 {
        let r = &y - &ds;
        let x = clip(&r);
        ds = &x - &r;
        let mut next = x.clone();
        for i in 0..k {
            next[(i, i)] = 1.0;
        }
        let change = (&next - &y).norm();
        y = next;
        if change < 1e-12 {
            break;
        }
    }
    let x = clip(&y);
    (0..k)
        .map(|i| {
            (0..k)
                .map(|j| {
                    if i == j {
                        1.0
                    } else {
                        x[(i, j)] / (x[(i, i)] * x[(j, j)]).sqrt()
                    }
                })
                .collect()
        })
        .collect()
}

/// A suggestion for a matrix that is not positive definite: the nearest valid one of the same
/// kind, rounded to 3 decimals (and checked to be valid after rounding).
pub fn suggestion(c: &Correlation) -> Option<Vec<Vec<f64>>> {
    let r = c.normal_scores();
    for floor in [1e-3, 1e-2, 5e-2, 0.1] {
        let near = nearest_correlation(&r, floor);
        let k = near.len();
        let entry = |i: usize, j: usize| {
            let (a, b) = (i.min(j), i.max(j));
            if a == b {
                return 1.0;
            }
            let y = match c.kind {
                CorrelationKind::Spearman => normal_to_spearman(near[a][b]),
                CorrelationKind::NormalScores => near[a][b],
            };
            ((y * 1000.0).round() / 1000.0).clamp(-1.0, 1.0)
        };
        let mut back = c.clone();
        back.matrix = (0..k)
            .map(|i| (0..k).map(|j| entry(i, j)).collect())
            .collect();
        if smallest_eigenvalue(&back.normal_scores()) > MIN_EIGENVALUE {
            return Some(back.matrix);
        }
    }
    None
}

/// A matrix as TOML (`[[1.0, 0.5], [0.5, 1.0]]`).
pub fn matrix_text(m: &[Vec<f64>]) -> String {
    let rows: Vec<String> = m
        .iter()
        .map(|row| {
            let xs: Vec<String> = row.iter().map(|x| format!("{x:?}")).collect();
            format!("[{}]", xs.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// A block prepared for the sampler: its quantities as indices into `study.quantities` in
/// ascending order, and the lower Cholesky factor of its normal-score matrix in that order.
#[derive(Debug, Clone, PartialEq)]
pub struct CopulaBlock {
    /// Indices into `study.quantities`, ascending (catalogue-id order).
    pub members: Vec<usize>,
    /// Row-major `k x k` lower Cholesky factor of the normal-score matrix in `members` order.
    pub l: Vec<f64>,
}

impl CopulaBlock {
    /// The prepared block of `c`, whose quantities are found in `names` (study order). `None`
    /// when a name is missing or the matrix is not positive definite (a validated study has
    /// neither).
    pub fn new(c: &Correlation, names: &[&str]) -> Option<Self> {
        let idx: Vec<usize> = c
            .quantities
            .iter()
            .map(|n| names.iter().position(|m| m == n))
            .collect::<Option<_>>()?;
        let mut order: Vec<usize> = (0..idx.len()).collect();
        order.sort_by_key(|&a| idx[a]);
        let r = c.normal_scores();
        let permuted: Vec<Vec<f64>> = order
            .iter()
            .map(|&a| order.iter().map(|&b| r[a][b]).collect())
            .collect();
        let l = cholesky(&permuted)?;
        Some(CopulaBlock {
            members: order.iter().map(|&a| idx[a]).collect(),
            l,
        })
    }

    pub fn len(&self) -> usize {
        self.members.len()
    }

    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// `L[j][m]`.
    pub fn at(&self, j: usize, m: usize) -> f64 {
        self.l[j * self.len() + m]
    }

    /// Whether row `j` of `L` is the unit vector `e_j`: member `j` is uncorrelated with the
    /// members before it and keeps its independent draw exactly.
    pub fn row_is_unit(&self, j: usize) -> bool {
        self.at(j, j) == 1.0 && (0..j).all(|m| self.at(j, m) == 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(m: Vec<Vec<f64>>, kind: CorrelationKind) -> Correlation {
        Correlation {
            quantities: (0..m.len()).map(|i| format!("q{i}")).collect(),
            matrix: m,
            kind,
        }
    }

    /// The conversion pair is an inverse pair, fixes 0 and +-1, and `r >= rho` in absolute value
    /// (Pearson's correction 2 sin(pi rho/6) at rho = 0.5 is 0.5176...).
    #[test]
    fn spearman_and_normal_scores_convert_both_ways() {
        for k in -100..=100 {
            let rho = k as f64 / 100.0;
            let r = spearman_to_normal(rho);
            assert!((normal_to_spearman(r) - rho).abs() < 1e-15, "{rho}");
            assert!(r.abs() >= rho.abs() - 1e-16 && r.abs() <= 1.0 + 1e-15);
        }
        assert_eq!(spearman_to_normal(0.0), 0.0);
        assert!((spearman_to_normal(1.0) - 1.0).abs() < 1e-15);
        assert!((spearman_to_normal(0.5) - 2.0 * (PI / 12.0).sin()).abs() < 1e-16);
        assert!((spearman_to_normal(0.5) - 0.517_638_090_205_041_5).abs() < 1e-15);
    }

    /// The Cholesky factor reproduces the matrix; the smallest eigenvalue of the equicorrelation
    /// matrix (1 - a) I + a J is 1 - a (for a > 0) and 1 + (k - 1) a (for a < 0).
    #[test]
    fn cholesky_and_eigenvalues_match_closed_forms() {
        for (k, a) in [(3usize, 0.8), (4, 0.3), (3, -0.4), (5, -0.2)] {
            let m: Vec<Vec<f64>> = (0..k)
                .map(|i| (0..k).map(|j| if i == j { 1.0 } else { a }).collect())
                .collect();
            let want = if a > 0.0 {
                1.0 - a
            } else {
                1.0 + (k as f64 - 1.0) * a
            };
            assert!((smallest_eigenvalue(&m) - want).abs() < 1e-12, "{k} {a}");
            let l = cholesky(&m).expect("positive definite");
            for i in 0..k {
                for j in 0..k {
                    let s: f64 = (0..k).map(|n| l[i * k + n] * l[j * k + n]).sum();
                    assert!((s - m[i][j]).abs() < 1e-14);
                    if j > i {
                        assert_eq!(l[i * k + j], 0.0);
                    }
                }
            }
        }
        // -0.6 three ways has eigenvalue 1 - 1.2 < 0: no factor.
        let bad = vec![
            vec![1.0, -0.6, -0.6],
            vec![-0.6, 1.0, -0.6],
            vec![-0.6, -0.6, 1.0],
        ];
        assert!(cholesky(&bad).is_none());
        assert!((smallest_eigenvalue(&bad) + 0.2).abs() < 1e-12);
    }

    /// The nearest correlation matrix of an invalid one is valid (unit diagonal, smallest
    /// eigenvalue at the floor), symmetric, and a valid matrix is its own nearest.
    #[test]
    fn nearest_correlation_is_valid_and_fixes_valid_matrices() {
        let bad = vec![
            vec![1.0, 0.9, -0.9],
            vec![0.9, 1.0, 0.9],
            vec![-0.9, 0.9, 1.0],
        ];
        assert!(smallest_eigenvalue(&bad) < 0.0);
        let near = nearest_correlation(&bad, 1e-3);
        for (i, row) in near.iter().enumerate() {
            assert_eq!(row[i], 1.0);
            for (j, x) in row.iter().enumerate() {
                assert!((x - near[j][i]).abs() < 1e-12);
            }
        }
        assert!(smallest_eigenvalue(&near) > 5e-4);
        let good = vec![vec![1.0, 0.5], vec![0.5, 1.0]];
        let same = nearest_correlation(&good, 1e-3);
        assert!((same[0][1] - 0.5).abs() < 1e-9);
        // The suggestion, rounded, is still valid, for both kinds.
        for kind in [CorrelationKind::Spearman, CorrelationKind::NormalScores] {
            let s = suggestion(&block(bad.clone(), kind)).expect("a suggestion");
            let c = block(s, kind);
            assert!(smallest_eigenvalue(&c.normal_scores()) > MIN_EIGENVALUE);
            assert!(c.matrix.iter().flatten().all(|x| x.abs() <= 1.0));
            assert!((0..3).all(|i| (0..3).all(|j| c.matrix[i][j] == c.matrix[j][i])));
        }
    }

    /// The block orders its members by study index and permutes the matrix with them.
    #[test]
    fn copula_block_follows_study_order() {
        let c = Correlation {
            quantities: vec!["b".into(), "a".into()],
            matrix: vec![vec![1.0, 0.3], vec![0.3, 1.0]],
            kind: CorrelationKind::NormalScores,
        };
        let b = CopulaBlock::new(&c, &["a", "x", "b"]).unwrap();
        assert_eq!(b.members, vec![0, 2]);
        assert!(b.row_is_unit(0));
        assert!(!b.row_is_unit(1));
        assert!((b.at(1, 0) - 0.3).abs() < 1e-15);
        assert!((b.at(1, 1) - (1.0f64 - 0.09).sqrt()).abs() < 1e-15);
        assert!(CopulaBlock::new(&c, &["a"]).is_none());
        assert!(block(
            vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            CorrelationKind::Spearman
        )
        .is_identity());
        assert!(!c.is_identity());
    }
}
