//! `eyeforge`: the command-line shell over `eyeforge-pipeline`.
//!
//! This binary is glue: it parses flags, drives progress bars, and maps errors to exit codes
//! (0 success, 1 failure, 2 bad input or usage). All work happens in the library.

// The commands' doc comments are clap's help text, where `[surfaces]` names a spec table,
// not an item to link.
#![allow(rustdoc::broken_intra_doc_links)]

mod cmd;
mod progress;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Finite-element-ready 3D eye models from a photograph of a meridional tissue slice.
#[derive(Parser, Debug)]
#[command(name = "eyeforge", version, about, long_about = None, propagate_version = true)]
struct Cli {
    /// Print nothing but errors (no progress bars, no summaries).
    #[arg(long, short, global = true)]
    quiet: bool,
    /// Worker threads (default: all cores).
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Generate a realistic synthetic slice photograph with exact ground truth.
    Phantom(cmd::phantom::Args),
    /// Propose a build spec from a slice image alone: initial regions, channels, a first
    /// axis and the scale (spec.toml and init.png).
    Init(cmd::init::Args),
    /// Segment the structures of a slice image as a spec.toml describes (DRLSE level sets).
    Segment(cmd::segment::Args),
    /// Segment a slice and build its 3D eye model: model.json, surfaces, figures, report.
    Build(cmd::build::Args),
    /// Write the model of a published schematic eye (model.json, surfaces, section, report).
    Schematic(cmd::schematic::Args),
    /// Finite-element meshes of a model.json: 2D axisymmetric or 3D by revolution, with a
    /// quality report (msh, vtu, inp, feb).
    Mesh(cmd::mesh::Args),
    /// Finite-element analyses of a model.json on its axisymmetric mesh: intraocular-pressure
    /// inflation by eyeforge's solver or CalculiX (results.json, VTU, analysis.inp, figures).
    Analyze(cmd::analyze::Args),
    /// Deform a tissue surface with the mass-spring model (virtual surgery): VTK, PLY, energies, plots.
    Simulate(cmd::simulate::Args),
    /// Run the whole pipeline on a generated phantom and score it against its truth.
    Demo(cmd::demo::Args),
    /// The workbench: a local web application for building a model from a slice, end to end.
    Serve(cmd::serve::Args),
    /// Benchmarks: level-set throughput and a full large-image segmentation.
    Bench(eyeforge_bench::command::Args),
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_error(&e),
    };
    if let Some(n) = cli.threads {
        if !(1..=MAX_THREADS).contains(&n) {
            eprintln!("eyeforge: --threads {n}: must be between 1 and {MAX_THREADS}");
            return ExitCode::from(2);
        }
        if let Err(e) = rayon_init(n) {
            eprintln!("eyeforge: --threads {n}: could not start the worker threads ({e})");
            return ExitCode::from(2);
        }
    }
    if !matches!(cli.command, Command::Serve(_)) {
        remove_partial_output_on_signal();
    }
    let result = match cli.command {
        Command::Phantom(a) => cmd::phantom::execute(a, cli.quiet),
        Command::Init(a) => cmd::init::execute(a, cli.quiet),
        Command::Segment(a) => cmd::segment::execute(a, cli.quiet),
        Command::Build(a) => cmd::build::execute(a, cli.quiet),
        Command::Schematic(a) => cmd::schematic::execute(a, cli.quiet),
        Command::Simulate(a) => cmd::simulate::execute(a, cli.quiet),
        Command::Demo(a) => cmd::demo::execute(a, cli.quiet),
        Command::Mesh(a) => cmd::mesh::execute(a, cli.quiet),
        Command::Analyze(a) => cmd::analyze::execute(a, cli.quiet),
        Command::Bench(a) => eyeforge_bench::command::execute(a, cli.quiet),
        Command::Serve(a) => cmd::serve::execute(a, cli.quiet),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(_) if eyeforge_pipeline::output::stopping() => {
            // A signal removed the unfinished output under the run, which then failed; the
            // handler exits with 128 + the signal, so its code (not 1) is what the shell sees.
            for _ in 0..500 {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            ExitCode::from(1)
        }
        Err(e) => {
            // Pipeline errors already name the file and the cause on one line.
            match e.downcast_ref::<eyeforge_pipeline::Error>() {
                Some(pe) => {
                    eprintln!(
                        "eyeforge: {}",
                        escape_controls(&compact_numbers(&pe.to_string()))
                    );
                    ExitCode::from(if pe.is_bad_input() { 2 } else { 1 })
                }
                None => {
                    eprintln!(
                        "eyeforge: {}",
                        escape_controls(&compact_numbers(&format!("{e:#}")))
                    );
                    ExitCode::from(1)
                }
            }
        }
    }
}

/// On SIGINT, SIGTERM or SIGHUP, removes the run's unfinished output (its staging directories)
/// and exits with 128 + the signal's number, as a shell reports a process the signal ended.
/// The workbench keeps its own Ctrl-C handling (a graceful shutdown).
fn remove_partial_output_on_signal() {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
            return;
        };
        std::thread::spawn(move || {
            if let Some(sig) = signals.forever().next() {
                eyeforge_pipeline::output::abandon_all();
                eprintln!("eyeforge: interrupted; the unfinished output was removed");
                std::process::exit(128 + sig);
            }
        });
    }
}

/// `msg` with every control character written as an escape (`\n`, `\u{1b}`): names read
/// from a user's files (a tissue in model.json) reach the message, and a newline would break
/// its one line, an ESC or OSC sequence rewrite the user's terminal.
fn escape_controls(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    for c in msg.chars() {
        match c {
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// A command line clap could not parse: `--help` and `--version` print as clap prints them;
/// every other error is one line (`eyeforge: MESSAGE (see --help)`, clap's message with its
/// usage block dropped and its detail lines joined), exit code 2, like every other bad input.
fn clap_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = e.print();
        return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
    }
    eprintln!(
        "eyeforge: {} (see --help)",
        one_line(&e.render().to_string())
    );
    ExitCode::from(2)
}

/// Clap's rendered error as one line: the lines before its `Usage:` block, trimmed and joined,
/// without the leading `error: `.
fn one_line(rendered: &str) -> String {
    let body: Vec<&str> = rendered
        .lines()
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    body.join(" ").trim_start_matches("error: ").to_string()
}

/// `msg` with every decimal number of more than 15 integer digits, or with more than 9 zeros
/// after its point before the first other digit, written in scientific notation: Rust prints an
/// `f64` such as 1e300 in full, so a message quoting an absurd input would carry 300 digits.
fn compact_numbers(msg: &str) -> String {
    let b = msg.as_bytes();
    let mut out = String::with_capacity(msg.len());
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric());
        if !starts {
            let ch = msg[i..].chars().next().unwrap_or(' ');
            out.push(ch);
            i += ch.len_utf8();
            continue;
        }
        let mut j = i;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        let int_digits = j - i;
        let mut end = j;
        let mut lead_zeros = 0;
        if j + 1 < b.len() && b[j] == b'.' && b[j + 1].is_ascii_digit() {
            end = j + 1;
            while end < b.len() && b[end] == b'0' {
                end += 1;
                lead_zeros += 1;
            }
            while end < b.len() && b[end].is_ascii_digit() {
                end += 1;
            }
        }
        let text = &msg[i..end];
        let long = int_digits > 15 || (int_digits == 1 && b[i] == b'0' && lead_zeros > 9);
        match text.parse::<f64>() {
            Ok(v) if long && v != 0.0 => out.push_str(&format!("{v:e}")),
            _ => out.push_str(text),
        }
        i = end;
    }
    out
}

/// Tells glibc's allocator to serve every allocation from its heap and to keep freed memory
/// (up to 1 GiB at the top of the heap) for reuse, instead of giving each large block its own
/// `mmap` and unmapping it on `free`.
///
/// A segmentation of a 4096² image allocates and frees dozens of 16–64 MiB grids; by default
/// each is a fresh mapping whose every page faults and is zeroed by the kernel on first touch.
/// That was a third of the CPU time of `eyeforge bench segment` (2.4 s of system time in a
/// 5.4 s run; 0.4 s with this setting, for 3 % more peak memory).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn keep_freed_memory() {
    // SAFETY: `mallopt` only sets allocator parameters; it is called first thing in `main`,
    // before any other thread exists. A refused setting (return value 0) leaves the default.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

/// Upper bound of `--threads` (each worker is an OS thread with its own stack).
const MAX_THREADS: usize = 1024;

fn rayon_init(n: usize) -> Result<(), String> {
    eyeforge_pipeline::set_threads(n).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped() {
        let name = "cornea\n\u{1b}]0;pwned\u{7}\r";
        let m = escape_controls(&format!("tissue `{name}` appears twice"));
        assert_eq!(
            m,
            "tissue `cornea\\n\\u{1b}]0;pwned\\u{7}\\r` appears twice"
        );
        assert!(!m.chars().any(char::is_control));
        assert_eq!(escape_controls("µm ±1 °"), "µm ±1 °");
    }

    #[test]
    fn long_numbers_are_written_in_scientific_notation() {
        let big = format!("noise = {} is outside [0, 50]", 1e300);
        assert_eq!(compact_numbers(&big), "noise = 1e300 is outside [0, 50]");
        let small = format!("dt {} ms", 1e-15);
        assert_eq!(compact_numbers(&small), "dt 1e-15 ms");
        let neg = format!("--axial-length {}: too long", -2.5e40);
        assert_eq!(compact_numbers(&neg), "--axial-length -2.5e40: too long");
        // Ordinary numbers, names with digits, paths and sizes are left alone.
        for s in [
            "image is 8000×8000: 2.0 GB, seed 12345678, 0.000123 mm",
            "structure globe_outer2: 123456789012345 px",
            "a/b/slice12.png: line 3",
        ] {
            assert_eq!(compact_numbers(s), s);
        }
    }
}
