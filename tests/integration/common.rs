//! Helpers shared by the integration tests.

/// A tiny deterministic generator for test points (splitmix64), so tests need no RNG crate.
pub struct Points(pub u64);

impl Points {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Runs `study` to completion on the CPU f64 path into the run directory `dir` (which must not
/// exist or be empty): the whole-study run the report, golden and report-number tests read.
pub fn run_cpu_f64(
    study: &auvmc::study::Study,
    dir: &std::path::Path,
) -> auvmc::analysis::run::RunResult {
    let res = auvmc::analysis::run::run_study(
        study,
        &auvmc::backend::cpu::CpuBackend::new(auvmc::backend::cpu::Precision::F64),
        &auvmc::analysis::run::RunOptions {
            out: Some(dir.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("study {} does not run: {e:#}", study.name));
    assert!(!res.interrupted);
    res
}
