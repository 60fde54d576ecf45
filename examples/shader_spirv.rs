//! Writes every compute module the project builds as SPIR-V, as wgpu's Vulkan backend hands it to
//! a hardware GPU's driver (`shader::RUNTIME_CHECKS`), so that its registers and spills can be measured for real GPUs without one
//! (`bench/gpu/shader-stats.sh`).
//!
//!     cargo run --release --example shader_spirv -- OUT_DIR
//!
//! writes `OUT_DIR/<module>.spv` for each module and `OUT_DIR/modules.json`, a list of
//! `{ "file": ..., "bindings": N, "entries": [...] }` (N storage buffers of group 0, bound 0..N-1),
//! and beside each module the assembled WGSL it came from (`<module>.wgsl`).
//!
//!     cargo run --release --example shader_spirv -- OUT_DIR FILE.wgsl...
//!
//! translates the given WGSL files instead (a candidate kernel, measured without a rebuild).

use auvmc::backend::gpu::shader;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(out) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: shader_spirv OUT_DIR");
        return ExitCode::from(2);
    };
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("shader_spirv: cannot create {}: {e}", out.display());
        return ExitCode::from(3);
    }
    let files: Vec<PathBuf> = std::env::args_os().skip(2).map(PathBuf::from).collect();
    let modules: Vec<(String, String)> = if files.is_empty() {
        shader::modules()
            .into_iter()
            .map(|(n, s)| (n.to_string(), s))
            .collect()
    } else {
        let mut v = Vec::new();
        for f in &files {
            let name = f
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            match std::fs::read_to_string(f) {
                Ok(s) => v.push((name, s)),
                Err(e) => {
                    eprintln!("shader_spirv: cannot read {}: {e}", f.display());
                    return ExitCode::from(2);
                }
            }
        }
        v
    };
    let mut list = Vec::new();
    for (name, source) in modules {
        let m = match shader::spirv(&source, shader::RUNTIME_CHECKS) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("shader_spirv: module {name} does not translate:\n{e}");
                return ExitCode::from(1);
            }
        };
        let file = format!("{name}.spv");
        if files.is_empty() {
            if let Err(e) = std::fs::write(out.join(format!("{name}.wgsl")), &source) {
                eprintln!("shader_spirv: cannot write {name}.wgsl: {e}");
                return ExitCode::from(3);
            }
        }
        let bytes: Vec<u8> = m.words.iter().flat_map(|w| w.to_le_bytes()).collect();
        if let Err(e) = std::fs::write(out.join(&file), bytes) {
            eprintln!("shader_spirv: cannot write {file}: {e}");
            return ExitCode::from(3);
        }
        println!(
            "{file}: {} words, {} storage bindings, entries {}",
            m.words.len(),
            m.storage_bindings,
            m.entries.join(" ")
        );
        list.push(serde_json::json!({
            "file": file,
            "bindings": m.storage_bindings,
            "entries": m.entries,
        }));
    }
    let json = serde_json::to_string_pretty(&list).expect("a list of plain values");
    if let Err(e) = std::fs::write(out.join("modules.json"), json + "\n") {
        eprintln!("shader_spirv: cannot write modules.json: {e}");
        return ExitCode::from(3);
    }
    ExitCode::SUCCESS
}
