//! Variance-based (Sobol') sensitivity indices: a Saltelli design on an Owen-scrambled Sobol
//! sequence and Jansen's estimators of the first-order and total indices, with bootstrap
//! intervals and a convergence check. Pure arithmetic: knows nothing of studies or files.
//!
//! **Design** (Saltelli 2002/2010). Two `n_base x d` matrices `A` and `B` of points of the unit
//! cube, `A` from dimensions `0 .. d` and `B` from dimensions `d .. 2d` of one scrambled Sobol
//! sequence (the `sobol_burley` crate: Burley's Owen scrambling, seedable; at most 2^16 points
//! and 256 dimensions, so `n_base <= 65536` and `d <= 128`), and for each input `i` the matrix
//! `A_B^(i)`: `A` with column `i` taken from `B`. The design has `n_base (d + 2)` points, in the
//! order `A`, `B`, `A_B^(0)`, ..., `A_B^(d-1)` (row `j` of each block together).
//! `n_base` must be a power of two: a prefix of `2^k` points of the sequence is a net, which is
//! what makes the first half of the design a design of its own.
//!
//! **Estimators** (Jansen 1999; Saltelli et al. 2010, table 2, (b) and (f)): with `V` the
//! variance of the `2 n_base` outputs of `A` and `B` (divisor `2 n_base`),
//! `S1_i = (V - (1/2n) sum_j (f(B)_j - f(A_B^(i))_j)^2) / V` and
//! `ST_i = (1/2n) sum_j (f(A)_j - f(A_B^(i))_j)^2 / V`.
//! An output constant over the design has no indices (`None`).
//!
//! **Intervals**: percentile bootstrap over the rows `j` (the same resampled rows for every
//! index), `n_boot` resamples at the given confidence. **Convergence**: the same estimators on
//! the first half of the rows (`n_base / 2`).

pub use crate::study::saltelli::{check_n_base, SobolError, MAX_INPUTS, MAX_N_BASE};

/// A Saltelli design (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saltelli {
    pub n_base: u32,
    pub inputs: usize,
    pub seed: u32,
}

/// Which block of the design a point belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Block {
    A,
    B,
    /// `A_B^(i)`.
    AB(usize),
}

impl Saltelli {
    pub fn new(n_base: u64, inputs: usize, seed: u64) -> Result<Saltelli, SobolError> {
        let n_base = check_n_base(n_base)?;
        if inputs == 0 || inputs > MAX_INPUTS {
            return Err(SobolError::Inputs(inputs));
        }
        Ok(Saltelli {
            n_base,
            inputs,
            seed: (seed ^ (seed >> 32)) as u32,
        })
    }

    /// Points of the design: `n_base (d + 2)`.
    pub fn runs(&self) -> usize {
        self.n_base as usize * (self.inputs + 2)
    }

    /// Coordinate `dim` (in `0 .. 2d`) of row `j`, in the open interval (0, 1): the sequence's
    /// value, moved to the middle of its cell of width 2^-23 (the crate returns multiples of it,
    /// 0 included; a quantile function needs `u > 0`).
    pub fn unit(&self, j: u32, dim: usize) -> f64 {
        const CELL: f64 = (1u32 << 23) as f64;
        let s = f64::from(sobol_burley::sample(j, dim as u32, self.seed));
        ((s * CELL).floor() + 0.5) / CELL
    }

    /// The block and row of design point `r`.
    pub fn locate(&self, r: usize) -> (Block, u32) {
        let n = self.n_base as usize;
        let (b, j) = (r / n, (r % n) as u32);
        let block = match b {
            0 => Block::A,
            1 => Block::B,
            k => Block::AB(k - 2),
        };
        (block, j)
    }

    /// Design point `r` (module docs for the order), `d` coordinates in (0, 1).
    pub fn point(&self, r: usize) -> Vec<f64> {
        let d = self.inputs;
        let (block, j) = self.locate(r);
        (0..d)
            .map(|i| match block {
                Block::A => self.unit(j, i),
                Block::B => self.unit(j, d + i),
                Block::AB(k) if k == i => self.unit(j, d + i),
                Block::AB(_) => self.unit(j, i),
            })
            .collect()
    }

    /// Every point of the design, in order.
    pub fn points(&self) -> Vec<Vec<f64>> {
        (0..self.runs()).map(|r| self.point(r)).collect()
    }
}

/// First-order and total indices, one per input.
#[derive(Debug, Clone, PartialEq)]
pub struct Indices {
    pub s1: Vec<f64>,
    pub st: Vec<f64>,
}

/// Jansen's estimators (module docs) over the rows `rows` of the outputs `f` of a design of
/// `n_base` rows and `inputs` inputs, in design order. `None` when the outputs of `A` and `B`
/// over these rows are constant.
pub fn jansen_rows(f: &[f64], n_base: usize, inputs: usize, rows: &[usize]) -> Option<Indices> {
    assert_eq!(
        f.len(),
        n_base * (inputs + 2),
        "outputs do not fit the design"
    );
    let m = rows.len() as f64;
    if rows.is_empty() {
        return None;
    }
    let fa = |j: usize| f[j];
    let fb = |j: usize| f[n_base + j];
    let fab = |i: usize, j: usize| f[(2 + i) * n_base + j];
    let mean = rows.iter().map(|&j| fa(j) + fb(j)).sum::<f64>() / (2.0 * m);
    let v = rows
        .iter()
        .map(|&j| (fa(j) - mean).powi(2) + (fb(j) - mean).powi(2))
        .sum::<f64>()
        / (2.0 * m);
    if v <= 0.0 || !v.is_finite() {
        return None;
    }
    let mut s1 = Vec::with_capacity(inputs);
    let mut st = Vec::with_capacity(inputs);
    for i in 0..inputs {
        let (mut sb, mut sa) = (0.0, 0.0);
        for &j in rows {
            sb += (fb(j) - fab(i, j)).powi(2);
            sa += (fa(j) - fab(i, j)).powi(2);
        }
        s1.push((v - sb / (2.0 * m)) / v);
        st.push(sa / (2.0 * m) / v);
    }
    Some(Indices { s1, st })
}

/// Jansen's estimators over every row.
pub fn jansen(f: &[f64], n_base: usize, inputs: usize) -> Option<Indices> {
    let rows: Vec<usize> = (0..n_base).collect();
    jansen_rows(f, n_base, inputs, &rows)
}

/// The indices of one input with their intervals and the first-half values.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub s1: f64,
    pub s1_lo: f64,
    pub s1_hi: f64,
    pub st: f64,
    pub st_lo: f64,
    pub st_hi: f64,
    /// From the first half of the rows (`None` when constant there).
    pub s1_half: Option<f64>,
    pub st_half: Option<f64>,
}

/// A deterministic generator for the bootstrap (splitmix64).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// The indices of every input (`None` for an output constant over the design), with percentile
/// bootstrap intervals at `confidence` from `n_boot` resamples of the rows (seeded by `seed`), and
/// the first-half values.
pub fn estimate(
    f: &[f64],
    n_base: usize,
    inputs: usize,
    n_boot: usize,
    confidence: f64,
    seed: u64,
) -> Option<Vec<Estimate>> {
    let full = jansen(f, n_base, inputs)?;
    let half_rows: Vec<usize> = (0..n_base / 2).collect();
    let half = jansen_rows(f, n_base, inputs, &half_rows);
    let mut rng = SplitMix(seed ^ BOOT_SALT);
    let mut boot_s1 = vec![Vec::with_capacity(n_boot); inputs];
    let mut boot_st = vec![Vec::with_capacity(n_boot); inputs];
    let mut rows = vec![0usize; n_base];
    for _ in 0..n_boot {
        for r in rows.iter_mut() {
            *r = (rng.next() % n_base as u64) as usize;
        }
        if let Some(b) = jansen_rows(f, n_base, inputs, &rows) {
            for i in 0..inputs {
                boot_s1[i].push(b.s1[i]);
                boot_st[i].push(b.st[i]);
            }
        }
    }
    let alpha = (1.0 - confidence) / 2.0;
    let ci = |v: &mut Vec<f64>, point: f64| -> (f64, f64) {
        if v.is_empty() {
            return (point, point);
        }
        v.sort_by(f64::total_cmp);
        (
            super::quantile_linear(v, alpha),
            super::quantile_linear(v, 1.0 - alpha),
        )
    };
    Some(
        (0..inputs)
            .map(|i| {
                let (s1_lo, s1_hi) = ci(&mut boot_s1[i], full.s1[i]);
                let (st_lo, st_hi) = ci(&mut boot_st[i], full.st[i]);
                Estimate {
                    s1: full.s1[i],
                    s1_lo,
                    s1_hi,
                    st: full.st[i],
                    st_lo,
                    st_hi,
                    s1_half: half.as_ref().map(|h| h.s1[i]),
                    st_half: half.as_ref().map(|h| h.st[i]),
                }
            })
            .collect(),
    )
}

/// The bootstrap stream's salt.
const BOOT_SALT: u64 = 0x5eed_50b0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn n_base_must_be_a_power_of_two() {
        assert_eq!(check_n_base(1024), Ok(1024));
        assert_eq!(check_n_base(1000), Err(SobolError::NotPowerOfTwo(1000)));
        assert_eq!(check_n_base(1), Err(SobolError::NBaseRange(1)));
        assert_eq!(check_n_base(1 << 17), Err(SobolError::NBaseRange(1 << 17)));
        assert!(Saltelli::new(8, 0, 1).is_err());
    }

    #[test]
    fn design_blocks() {
        let s = Saltelli::new(8, 3, 7).unwrap();
        assert_eq!(s.runs(), 40);
        let p = s.points();
        for j in 0..8 {
            let (a, b) = (&p[j], &p[8 + j]);
            for i in 0..3 {
                let ab = &p[(2 + i) * 8 + j];
                for k in 0..3 {
                    assert_eq!(ab[k], if k == i { b[k] } else { a[k] });
                }
            }
        }
        // Every coordinate is in (0, 1), and each column of A is stratified (one point per 1/8).
        for i in 0..3 {
            let mut cells: Vec<usize> = p[..8].iter().map(|x| (x[i] * 8.0) as usize).collect();
            cells.sort();
            assert_eq!(cells, (0..8).collect::<Vec<_>>());
        }
        assert!(p.iter().flatten().all(|&u| u > 0.0 && u < 1.0));
    }

    #[test]
    fn coordinates_are_the_middles_of_the_sequences_cells() {
        // The crate's values are multiples of 2^-23 in [0, 1); each coordinate is its value
        // moved up by half a cell, 2^-24, exactly.
        let s = Saltelli::new(256, 4, 9).unwrap();
        let half_cell = 2f64.powi(-24);
        for j in 0..256 {
            for dim in 0..8 {
                let raw = f64::from(sobol_burley::sample(j, dim as u32, s.seed));
                assert_eq!((raw * 2f64.powi(23)).fract(), 0.0, "{raw}");
                assert_eq!(s.unit(j, dim) - raw, half_cell, "row {j} dim {dim}");
            }
        }
    }

    #[test]
    fn bootstrap_generator_is_splitmix64() {
        // The first outputs of Vigna's reference splitmix64.c from the state 1234567, as
        // published with it (and reproduced by every port).
        let mut g = SplitMix(1234567);
        let got: Vec<u64> = (0..5).map(|_| g.next()).collect();
        assert_eq!(
            got,
            [
                6457827717110365317,
                3203168211198807973,
                9817491932198370423,
                4593380528125082431,
                16408922859458223821
            ]
        );
    }
}
