//! Whether this machine's CPU can run this binary. `.cargo/config.toml` builds for the CPU that
//! builds (`-C target-cpu=native`): on a cluster whose compute nodes are older than the login node,
//! such a binary dies of an illegal instruction somewhere in the middle of a run. `main` asks
//! [`missing_target_features`] first and stops with exit 3 and [`advice`] instead.

/// Calls `$m!` with the x86-64 instruction-set extensions that the SIMD packs and LLVM's code
/// generation use, the one list of them.
#[cfg(target_arch = "x86_64")]
macro_rules! with_x86_features {
    ($m:ident) => {
        $m!(
            "sse3",
            "ssse3",
            "sse4.1",
            "sse4.2",
            "popcnt",
            "avx",
            "avx2",
            "fma",
            "bmi1",
            "bmi2",
            "lzcnt",
            "movbe",
            "f16c",
            "avx512f",
            "avx512bw",
            "avx512cd",
            "avx512dq",
            "avx512vl",
            "avx512ifma",
            "avx512vbmi",
            "avx512vbmi2",
            "avx512vnni",
            "avx512bitalg",
            "avx512vpopcntdq",
            "avx512bf16",
            "avx512fp16",
            "gfni",
            "vaes",
            "vpclmulqdq",
        )
    };
}

/// The instruction-set extensions this binary was compiled to use (of those the SIMD packs and
/// LLVM's code generation use) that the running CPU lacks; empty where it has them all, and on
/// targets other than x86-64.
pub fn missing_target_features() -> Vec<&'static str> {
    #[allow(unused_mut)]
    let mut missing = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! check {
            ($($f:tt),* $(,)?) => {
                $(
                    if cfg!(target_feature = $f) && !std::arch::is_x86_feature_detected!($f) {
                        missing.push($f);
                    }
                )*
            };
        }
        with_x86_features!(check);
    }
    missing
}

/// The CPU this binary was built for, in words: the architecture and the instruction-set
/// extensions (of those [`missing_target_features`] checks) it was compiled to use, e.g.
/// `x86_64 +avx2,+fma,...`; recorded in shard manifests so that a merge can say what ran where.
pub fn build_target() -> String {
    #[allow(unused_mut)]
    let mut on: Vec<&str> = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        macro_rules! built {
            ($($f:tt),* $(,)?) => { $( if cfg!(target_feature = $f) { on.push($f); } )* };
        }
        with_x86_features!(built);
    }
    let plus: Vec<String> = on.iter().map(|f| format!("+{f}")).collect();
    format!("{} {}", std::env::consts::ARCH, plus.join(","))
        .trim_end()
        .to_string()
}

/// What to tell a user whose CPU lacks `missing`: which extensions, and how to build a binary for
/// the oldest CPU of a cluster.
pub fn advice(missing: &[&str]) -> String {
    format!(
        "this auvmc binary was built for a CPU with {} that this machine does not have (the \
         build uses `-C target-cpu=native` of the machine that built it).\n\
         hint: build on this machine, or for the cluster's oldest CPU, e.g. \
         RUSTFLAGS=\"-C target-cpu=x86-64-v3\" cargo build --release (AVX2 and FMA; \
         x86-64-v2 for older nodes)",
        missing.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_building_machine_runs_its_own_binary() {
        // Tests run on the machine that built them (as CI does): nothing may be missing.
        assert_eq!(missing_target_features(), Vec::<&str>::new());
    }

    #[test]
    fn the_advice_names_what_is_missing_and_a_portable_build() {
        let a = advice(&["avx512f", "avx512bw"]);
        assert!(a.contains("avx512f, avx512bw"), "{a}");
        assert!(a.contains("RUSTFLAGS=\"-C target-cpu=x86-64-v3\""), "{a}");
    }

    #[test]
    fn the_build_target_names_the_architecture() {
        assert!(build_target().starts_with(std::env::consts::ARCH));
    }
}
