//! `cargo run --release -p eyeforge-fuzz -- [--seconds S] [--seed N] [--only NAME]`: fuzzes
//! every parser for S seconds each (default 10) and prints the probe table; exit 1 when any
//! target panicked or gave a multi-line message.

use std::time::Duration;

use eyeforge_fuzz::{fuzz, quiet_panics, table, targets, Budget};

fn main() {
    let mut seconds = 10.0;
    let mut seed = 1u64;
    let mut only: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next().unwrap_or_else(|| {
                eprintln!("eyeforge-fuzz: {name} needs a value");
                std::process::exit(2)
            })
        };
        match a.as_str() {
            "--seconds" => seconds = value("--seconds").parse().unwrap_or(seconds),
            "--seed" => seed = value("--seed").parse().unwrap_or(seed),
            "--only" => only = Some(value("--only")),
            other => {
                eprintln!("eyeforge-fuzz: unknown argument {other:?} (--seconds S, --seed N, --only NAME)");
                std::process::exit(2)
            }
        }
    }
    let targets = targets();
    quiet_panics();
    let mut rows = Vec::new();
    let mut failed = false;
    for t in &targets {
        if only.as_deref().is_some_and(|o| !t.name.contains(o)) {
            continue;
        }
        let st = fuzz(t, Budget::Time(Duration::from_secs_f64(seconds)), seed);
        for m in st.panics.iter().chain(&st.multiline).chain(&st.bad_seeds) {
            eprintln!("{}: {m}", t.name);
        }
        failed |= st.failures > 0 || !st.bad_seeds.is_empty();
        rows.push((t.name, st));
    }
    print!("{}", table(&rows));
    if failed {
        std::process::exit(1);
    }
}
