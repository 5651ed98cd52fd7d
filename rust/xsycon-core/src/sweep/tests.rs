//! The sweep file's rules on real files: resume, refusal, torn and damaged rows, caps.

use super::*;

/// A small, fast sweep file (2 settings x 3 seeds) in a fresh temporary folder, removed
/// when the returned guard is dropped at the end of the test.
fn sweep_dir(extra: &str) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::Builder::new().prefix("xsycon-sweep-test-").tempdir().unwrap();
    let spec = dir.path().join("sweep.toml");
    std::fs::write(
        &spec,
        format!("max_ticks = 50\nnum_carriers = 5\n{extra}[sweep]\nseeds = 3\n[sweep.grid]\nkappa = [0.5, 1.6]\n"),
    )
    .unwrap();
    let out = dir.path().join("runs.csv");
    (dir, spec, out)
}

fn run(spec: &Path, out: &Path, resume: bool, force: bool) -> Result<SweepReport> {
    let s = SweepSpec::load(spec)?;
    let opts = SweepOptions { out: out.to_path_buf(), jobs: 2, resume, force };
    run_sweep(&s, &opts, |_, _| ControlFlow::Continue(()))
}

fn err(text: &str) -> String {
    let dir = std::env::temp_dir();
    SweepSpec::from_table(text.parse().unwrap(), &dir).unwrap_err().to_string()
}

#[test]
fn a_torn_last_row_is_dropped_and_run_again() {
    let (_dir, spec, out) = sweep_dir("");
    run(&spec, &out, false, false).unwrap();
    let full = std::fs::read(&out).unwrap();
    // Cut the file in the middle of the last row's last field, as a kill would.
    std::fs::write(&out, &full[..full.len() - 5]).unwrap();
    let r = run(&spec, &out, true, false).unwrap();
    assert_eq!((r.torn_rows_dropped, r.skipped, r.written), (1, 5, 1));
    assert_eq!(std::fs::read(&out).unwrap(), full, "resumed file equals the uninterrupted one");
}

#[test]
fn resume_refuses_a_file_made_by_a_changed_sweep() {
    let (_dir, spec, out) = sweep_dir("");
    run(&spec, &out, false, false).unwrap();
    let before = std::fs::read(&out).unwrap();
    let (_changed_dir, changed, _) = sweep_dir("hazard = 0.1\n");
    std::fs::copy(&changed, &spec).unwrap();
    let e = run(&spec, &out, true, false).unwrap_err().to_string();
    assert!(e.contains("different sweep") && e.contains("hazard"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), before, "a refused resume leaves the file alone");
}

#[test]
fn an_existing_file_is_kept_unless_resume_or_force() {
    let (_dir, spec, out) = sweep_dir("");
    run(&spec, &out, false, false).unwrap();
    let before = std::fs::read(&out).unwrap();
    let e = run(&spec, &out, false, false).unwrap_err().to_string();
    assert!(e.contains("--resume") && e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), before);
    let r = run(&spec, &out, true, false).unwrap();
    assert_eq!((r.skipped, r.written), (6, 0));
    let r = run(&spec, &out, false, true).unwrap();
    assert_eq!((r.skipped, r.written), (0, 6));
    assert_eq!(std::fs::read(&out).unwrap(), before, "same sweep, same bytes");
}

#[test]
fn a_header_alone_is_nothing_to_keep() {
    let (_dir, spec, out) = sweep_dir("");
    let columns = SweepSpec::load(&spec).unwrap().columns().join(",");
    std::fs::write(&out, format!("{columns}\n")).unwrap();
    let r = run(&spec, &out, false, false).unwrap();
    assert_eq!(r.written, 6, "overwritten without --force: it held no rows");
}

#[test]
fn a_damaged_middle_row_is_an_error_not_a_silent_skip() {
    let (_dir, spec, out) = sweep_dir("");
    run(&spec, &out, false, false).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "0.5,1";
    std::fs::write(&out, lines.join("\n") + "\n").unwrap();
    let e = run(&spec, &out, true, false).unwrap_err().to_string();
    assert!(e.contains("row 3") && e.contains("damaged"), "{e}");
}

#[test]
fn seeds_and_grids_are_checked_before_anything_is_allocated() {
    assert!(err("[sweep]\nseeds = []\n").contains("empty list"));
    assert!(err("[sweep]\nseeds = [1, 2, 1]\n").contains("seed 1 twice"));
    let e = err("[sweep]\nbase = \"no_such_base.toml\"\nseeds = 1\n");
    assert!(e.contains("`sweep.base` = \"no_such_base.toml\": no such file") && !e.contains("os error"), "{e}");
    assert!(err("[sweep]\nseeds = 2\n[sweep.grid]\nkappa = [0.5, 0.50]\n").contains("twice"));
    assert!(err("[sweep]\nseeds = 9223372036854775807\n").contains("more than one sweep may have"));
    let e = err("[sweep]\nseeds = 5000000\n[sweep.grid]\nkappa = [0.5, 0.8, 1.2, 1.6]\n");
    assert!(e.contains("20000000 runs"), "{}", &e[..e.len().min(300)]);
    let spec = SweepSpec::from_table("[sweep]\nseeds = 2\n".parse().unwrap(), &std::env::temp_dir()).unwrap();
    assert!(spec.clone().with_seed_count(1_000_000_000_000).is_err());
    assert!(spec.clone().with_seed_count(0).is_err());
    assert_eq!(spec.with_seed_count(4).unwrap().seeds, vec![1, 2, 3, 4]);
    let e = seed_range(u64::MAX, 2).unwrap_err().to_string();
    assert!(e.contains("largest seed"), "{e}");
}

#[test]
fn a_second_sweep_on_a_file_being_written_is_refused() {
    let (_dir, spec, out) = sweep_dir("");
    let plan = Arc::new(SweepPlan::new(&SweepSpec::load(&spec).unwrap()).unwrap());
    let opts = |resume, force| SweepOptions { out: out.clone(), jobs: 1, resume, force };
    let first = SweepFile::open(plan.clone(), &opts(false, false)).unwrap();
    let lock = out.with_file_name("runs.csv.lock");
    assert!(lock.exists(), "the first sweep holds {}", lock.display());
    // Whatever the second asks for, even --force, it must not touch the first's file.
    for (resume, force) in [(false, false), (true, false), (false, true)] {
        let Err(e) = SweepFile::open(plan.clone(), &opts(resume, force)) else {
            panic!("a second sweep opened the file (resume {resume}, force {force})");
        };
        let e = e.to_string();
        assert!(e.contains("another sweep is writing it") && e.contains("runs.csv.lock"), "{e}");
    }
    let report = first.finish(true).unwrap();
    assert!(report.interrupted);
    assert!(!lock.exists(), "the lock file is removed once its sweep ends");
    // Once the first has ended, the same sweep resumes its (headers-only) file.
    let r = run(&spec, &out, true, false).unwrap();
    assert_eq!(r.written, 6);
    assert!(!lock.exists());
}

#[cfg(unix)]
#[test]
fn an_output_that_is_not_a_file_is_refused_before_anything_is_written() {
    // A device such as /dev/null would be replaced by the rename that puts the finished
    // CSV in grid order, and /dev/zero read for rows would never end; a socket and a
    // folder stand in for them here (a FIFO would block an open forever if this broke).
    let (dir, spec, _) = sweep_dir("");
    let socket = dir.path().join("runs.sock");
    let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    let folder = dir.path().join("runs");
    std::fs::create_dir(&folder).unwrap();
    for (out, what) in [(&socket, "a device or other special file"), (&folder, "a folder")] {
        let e = run(&spec, out, false, true).unwrap_err().to_string();
        assert!(e.contains(&format!("is {what}, not a file")), "{e}");
        assert!(!crate::sweep::fingerprint_path(out).exists(), "no fingerprint written beside {}", out.display());
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&socket).unwrap().file_type().is_socket(), "the socket is left as it was");
}

/// `--out` naming the sweep file, its base, or (through the fingerprint beside it) the
/// sweep file again would overwrite what the sweep is read from, even with `force`: it is
/// refused, whatever the path's spelling, and the files are left as they were.
#[test]
fn an_output_that_is_the_sweep_file_or_its_base_is_refused() {
    let (dir, _, _) = sweep_dir("");
    let base = dir.path().join("base.toml");
    std::fs::write(&base, "max_ticks = 50\nnum_carriers = 5\n").unwrap();
    let spec = dir.path().join("runs.csv.sweep.toml");
    std::fs::write(&spec, "[sweep]\nbase = \"base.toml\"\nseeds = 2\n[sweep.grid]\nkappa = [0.5]\n").unwrap();
    let link = dir.path().join("link.toml");
    std::os::unix::fs::symlink(&spec, &link).unwrap();
    let before = (std::fs::read(&spec).unwrap(), std::fs::read(&base).unwrap());
    let spelled = dir.path().join(".").join("base.toml");
    for (out, words) in [
        (spec.clone(), "is the file this sweep is read from"),
        (link, "is the file this sweep is read from"),
        (spelled, "is the file this sweep is read from"),
        (dir.path().join("runs.csv"), "its fingerprint beside it"),
    ] {
        let e = run(&spec, &out, false, true).unwrap_err().to_string();
        assert!(e.contains(words) && e.contains("expected another"), "{}: {e}", out.display());
    }
    assert_eq!((std::fs::read(&spec).unwrap(), std::fs::read(&base).unwrap()), before);
    // Another output runs as before.
    let r = run(&spec, &dir.path().join("other.csv"), false, false).unwrap();
    assert_eq!(r.written, 2);
}

/// An override (the CLI's `--set`) gives the rows the same key written in the sweep file
/// gives, a swept key is refused, and a resume under another override is refused.
#[test]
fn an_override_is_the_key_in_the_file_and_a_swept_key_is_refused() {
    let (_dir, spec, out) = sweep_dir("");
    let over = |text: &str| -> toml::Table { text.parse().unwrap() };
    let with = SweepSpec::load(&spec).unwrap().with_overrides(over("hazard = 0.28\n")).unwrap();
    let opts = SweepOptions { out: out.clone(), jobs: 2, resume: false, force: false };
    run_sweep(&with, &opts, |_, _| ControlFlow::Continue(())).unwrap();
    let (_dir2, spec2, out2) = sweep_dir("hazard = 0.28\n");
    run(&spec2, &out2, false, false).unwrap();
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());

    let e = SweepSpec::load(&spec).unwrap().with_overrides(over("kappa = 1.0\n")).unwrap_err().to_string();
    assert!(e.contains("override `kappa`") && e.contains("swept by this sweep's grid"), "{e}");
    let e = SweepSpec::load(&spec).unwrap().with_overrides(over("hazard = 7.0\n")).unwrap_err().to_string();
    assert!(e.contains("override: key `hazard` = 7"), "{e}");
    let e = SweepSpec::load(&spec).unwrap().with_overrides(over("[sweep]\nseeds = 3\n")).unwrap_err().to_string();
    assert!(e.contains("override `sweep.seeds`: [sweep] is the sweep file's own table"), "{e}");

    let other = SweepSpec::load(&spec).unwrap().with_overrides(over("hazard = 0.1\n")).unwrap();
    let opts = SweepOptions { resume: true, ..opts };
    let e = run_sweep(&other, &opts, |_, _| ControlFlow::Continue(())).unwrap_err().to_string();
    assert!(e.contains("hazard"), "{e}");
}
