//! Property test: random and mutated study files never panic the parser, and every error it
//! returns carries a line and column when the file could be read.

use crate::common::Points;
use auvmc::study::parse_study;

const TOKENS: &[&str] = &[
    "[",
    "]",
    "[[",
    "]]",
    "=",
    "\"",
    "'",
    ",",
    "{",
    "}",
    ".",
    "-",
    "+",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "0",
    "-0.0",
    "1e-320",
    "true",
    "false",
    "\n",
    "#",
    " ",
    "\t",
    "\\u0000",
    "samples",
    "dt_s",
    "[study]",
    "[[controller]]",
    "preset",
    "\"tblf\"",
    "[uncertainty]",
    "\"vehicle.m11\"",
    "dist",
    "\"normal\"",
    "std",
    "pct",
    "beta_0",
    "[funnel]",
    "rho",
    "18446744073709551616",
    "4294967296",
    "é",
    "\u{feff}",
    "levels",
    "[controller.rbf]",
    "sines",
    "amp",
];

fn mutate(src: &str, pts: &mut Points) -> String {
    let mut b: Vec<u8> = src.as_bytes().to_vec();
    let edits = 1 + (pts.next_u64() % 6) as usize;
    for _ in 0..edits {
        let pos = if b.is_empty() {
            0
        } else {
            (pts.next_u64() % b.len() as u64) as usize
        };
        match pts.next_u64() % 5 {
            0 if !b.is_empty() => {
                b[pos] = (pts.next_u64() & 0xff) as u8;
            }
            1 if !b.is_empty() => {
                let len = 1 + (pts.next_u64() % 40) as usize;
                b.drain(pos..(pos + len).min(b.len()));
            }
            2 => {
                let t = TOKENS[(pts.next_u64() % TOKENS.len() as u64) as usize];
                b.splice(pos..pos, t.bytes());
            }
            3 if !b.is_empty() => {
                // Duplicate a slice (repeated keys and tables).
                let len = 1 + (pts.next_u64() % 80) as usize;
                let chunk: Vec<u8> = b[pos..(pos + len).min(b.len())].to_vec();
                let at = (pts.next_u64() % (b.len() as u64 + 1)) as usize;
                b.splice(at..at, chunk);
            }
            _ => {
                let t = TOKENS[(pts.next_u64() % TOKENS.len() as u64) as usize];
                b.extend_from_slice(t.as_bytes());
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

#[test]
fn mutated_study_files_never_panic_and_errors_have_positions() {
    let sources: Vec<String> = [
        "studies/paper.toml",
        "studies/quick.toml",
        "studies/template.toml",
    ]
    .iter()
    .map(|p| std::fs::read_to_string(p).unwrap())
    .collect();
    let mut pts = Points(2024);
    let (mut ok, mut err) = (0, 0);
    for i in 0..3000 {
        let src = &sources[i % sources.len()];
        let text = mutate(src, &mut pts);
        let result = std::panic::catch_unwind(|| parse_study(&text, "fuzz.toml"));
        match result {
            Err(_) => panic!("the parser panicked on mutation {i}:\n{text}"),
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                err += 1;
                assert!(
                    e.line().is_some() && e.column().is_some(),
                    "mutation {i}: error without a position: {e}\n{text}"
                );
                assert!(e.to_string().starts_with("fuzz.toml:"), "{e}");
            }
        }
    }
    // Both outcomes must occur, or the mutations are not exercising the parser.
    assert!(ok > 50 && err > 500, "ok {ok}, err {err}");
}

#[test]
fn random_bytes_never_panic() {
    let mut pts = Points(99);
    for _ in 0..2000 {
        let len = (pts.next_u64() % 300) as usize;
        let text: String = (0..len)
            .map(|_| TOKENS[(pts.next_u64() % TOKENS.len() as u64) as usize])
            .collect();
        let r = std::panic::catch_unwind(|| parse_study(&text, "random.toml"));
        assert!(r.is_ok(), "panic on:\n{text}");
    }
}
