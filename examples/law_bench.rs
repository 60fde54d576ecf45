//! Throughput of the law-file controllers against the presets they re-express, on the CPU path
//! in SIMD packs on one thread (f64 and f32): sample-steps per second over `quick.toml`'s draws,
//! 200 RK4 steps each. Run with `cargo run --release --example law_bench [instances]`; the numbers
//! are in docs/performance.md.
//! Each pair is measured alternately five times, best rate kept.

use auvmc::backend::cpu::{CpuBackend, Precision};
use auvmc::bench::{measure_cpu, BenchConfig};
use auvmc::study::parse_study;

fn main() {
    let n: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2048);
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/studies");
    let quick = std::fs::read_to_string(format!("{dir}/quick.toml")).expect("studies/quick.toml");
    let start = quick.find("[[controller]]").expect("controllers");
    let end = quick.find("[uncertainty]").expect("uncertainty");
    let req = quick.find("[requirements]").expect("requirements");
    let controllers = "[[controller]]\npreset = \"tblf\"\n[[controller]]\nname = \"tblf_law\"\nlaw = \"laws/tblf.law\"\n\
        [[controller]]\npreset = \"los_pid\"\n[[controller]]\nname = \"los_pid_law\"\nlaw = \"laws/los_pid.law\"\n";
    let text = format!("{}{controllers}{}", &quick[..start], &quick[end..req]);
    let study = parse_study(&text, &format!("{dir}/law_bench.toml")).expect("the bench study");
    println!("| controller | precision | sample-steps/s (1 thread, packs) | law / preset |");
    println!("|---|---|---:|---:|");
    // The machine may be shared: each pair (preset, law) is measured alternately, five times,
    // and the best rate of each is kept.
    for p in [Precision::F64, Precision::F32] {
        let backend = CpuBackend::with_threads(p, 1);
        for pair in [0usize, 2] {
            let mut best = [0.0f64; 2];
            for _ in 0..5 {
                for (k, b) in best.iter_mut().enumerate() {
                    let cfg = BenchConfig {
                        counts: vec![n],
                        steps: 200,
                        budget_s: 600.0,
                        controller: pair + k,
                    };
                    let rows = measure_cpu(&backend, &study, &cfg, |_| {});
                    *b = b.max(rows[0].sample_steps_per_s);
                }
            }
            let names = [
                &study.controllers[pair].name,
                &study.controllers[pair + 1].name,
            ];
            println!("| {} | {:?} | {:.3e} | |", names[0], p, best[0]);
            println!(
                "| {} | {:?} | {:.3e} | {:.2} |",
                names[1],
                p,
                best[1],
                best[1] / best[0]
            );
        }
    }
}
