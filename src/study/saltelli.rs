//! The limits of a Saltelli design on the scrambled Sobol sequence (`crate::stats::sobol`), which
//! bound the study key `[sensitivity] n_base` and the number of uncertain quantities that
//! `method = "sobol"` (and `auvmc sobol`) accept.

/// Largest `n_base` (the sequence has 2^16 points).
pub const MAX_N_BASE: u32 = 1 << 16;
/// Largest number of inputs (the sequence has 256 dimensions, the design takes two per input).
pub const MAX_INPUTS: usize = 128;

/// Why a design cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SobolError {
    #[error("n_base = {0} is not a power of two")]
    NotPowerOfTwo(u64),
    #[error("n_base = {0} is outside 2 ..= {MAX_N_BASE}")]
    NBaseRange(u64),
    #[error("{0} inputs: a Saltelli design on this sequence takes 1 ..= {MAX_INPUTS}")]
    Inputs(usize),
}

/// Checks `n_base`: a power of two in `2 ..= MAX_N_BASE`.
pub fn check_n_base(n_base: u64) -> Result<u32, SobolError> {
    if !(2..=MAX_N_BASE as u64).contains(&n_base) {
        return Err(SobolError::NBaseRange(n_base));
    }
    if !n_base.is_power_of_two() {
        return Err(SobolError::NotPowerOfTwo(n_base));
    }
    Ok(n_base as u32)
}
