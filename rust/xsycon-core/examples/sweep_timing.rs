//! The paper sweep's wall time, for comparing commits (docs/benchmarks.md, "Scale"):
//! `cargo run --release --example sweep_timing -- configs/paper_sweep.toml out.csv JOBS`
//! runs every run of the sweep file into `out.csv` (overwritten; its folder made if need
//! be) on JOBS threads (default 2) and prints the seconds; Ctrl-C stops it at once, the
//! rows written so far kept. It uses only `SweepSpec::load` and `run_sweep`, whose signatures
//! are the same back to 436fd1c (the commit the 30 s target was set on), so the file can
//! be copied into a worktree of an older commit and built there for a like-for-like run.
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use xsycon_core::sweep::{run_sweep, SweepOptions, SweepSpec};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(spec), Some(out)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: sweep_timing SWEEP.toml OUT.csv [JOBS]");
        std::process::exit(2);
    };
    let jobs = match args.get(3).map_or(Ok(2), |s| s.parse::<usize>()) {
        Ok(j) if j >= 1 => j,
        _ => {
            eprintln!("sweep_timing: JOBS `{}`: expected a whole number of threads, at least 1", args[3]);
            std::process::exit(2);
        }
    };
    let spec = SweepSpec::load(Path::new(spec)).unwrap_or_else(|e| {
        eprintln!("sweep_timing: {e}");
        std::process::exit(2);
    });
    let opts = SweepOptions { out: PathBuf::from(out), jobs, resume: false, force: true };
    let t0 = std::time::Instant::now();
    if let Err(e) = run_sweep(&spec, &opts, |_, _| ControlFlow::Continue(())) {
        eprintln!("sweep_timing: {e}");
        std::process::exit(1);
    }
    println!("{:.1} s", t0.elapsed().as_secs_f64());
}
