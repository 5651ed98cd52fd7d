//! Fidelity against the reference model: read a BehaviorSpace table (SPEC 11) and
//! compare our runs with it setting by setting with Welch's t (SPEC 12).

use crate::config::Config;
use crate::error::{Error, Result};
use crate::runner::{run_parallel, RunTask};
use crate::sim::Summary;
use std::ops::ControlFlow;
use std::path::Path;

/// Metrics compared: the run length (`[step]`), then SPEC 10's eight metrics in the
/// order of [`Summary::METRICS`].
pub const COMPARED: [&str; 9] = {
    let mut names = ["ticks"; 9];
    let mut i = 0;
    while i < Summary::METRICS.len() {
        names[i + 1] = Summary::METRICS[i];
        i += 1;
    }
    names
};
/// The reference table's column for each of [`COMPARED`].
const REF_COLUMNS: [&str; 9] = [
    "[step]",
    "service-throughput",
    "miss-rate",
    "mean-ttfr",
    "mean-latency",
    "energy-per-task",
    "coverage-entropy",
    "field-mean",
    "field-var",
];

/// One run of the reference table.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRun {
    pub num_carriers: u32,
    pub p_new_de: f64,
    pub hazard: f64,
    pub kappa: f64,
    pub seed: u64,
    /// Values in the order of [`COMPARED`].
    pub values: [f64; 9],
}

/// Read a BehaviorSpace "table" export: six header lines, the column names, then one
/// row per run (SPEC 11).
pub fn read_behaviorspace(path: &Path) -> Result<Vec<ReferenceRun>> {
    let err = |m: String| Error::Table { path: path.display().to_string(), message: m };
    if crate::text_file::is_special_file(path) {
        return Err(err("a device or other special file, not a file; expected a BehaviorSpace CSV table".into()));
    }
    let mut reader =
        csv::ReaderBuilder::new().has_headers(false).flexible(true).from_path(path).map_err(|e| err(e.to_string()))?;
    let mut header: Option<Vec<String>> = None;
    let mut runs = Vec::new();
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| err(e.to_string()))?;
        match &header {
            None => {
                if rec.get(0) == Some("[run number]") {
                    header = Some(rec.iter().map(String::from).collect());
                }
            }
            Some(h) => {
                let col = |name: &str| -> Result<f64> {
                    let i = h.iter().position(|c| c == name).ok_or_else(|| err(format!("no column `{name}`")))?;
                    let cell = rec.get(i).ok_or_else(|| err(format!("line {}: no value for `{name}`", line + 1)))?;
                    cell.trim()
                        .parse::<f64>()
                        .map_err(|_| err(format!("line {}: `{name}` = {cell:?} is not a number", line + 1)))
                };
                let mut values = [0.0; 9];
                for (v, name) in values.iter_mut().zip(REF_COLUMNS) {
                    *v = col(name)?;
                }
                runs.push(ReferenceRun {
                    num_carriers: col("num-carriers")? as u32,
                    p_new_de: col("p-new-DE")?,
                    hazard: col("max-blocked-frac")?,
                    kappa: col("kappa")?,
                    seed: col("run-seed")? as u64,
                    values,
                });
            }
        }
    }
    if header.is_none() {
        return Err(err("no `[run number]` header line: not a BehaviorSpace table export".into()));
    }
    Ok(runs)
}

/// Welch's t statistic of mean(a) - mean(b). Equal constant samples give 0; unequal
/// constant samples give +-inf.
pub fn welch_t(a: &[f64], b: &[f64]) -> f64 {
    let mv = |x: &[f64]| {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        let v = if x.len() > 1 { x.iter().map(|y| (y - m) * (y - m)).sum::<f64>() / (n - 1.0) } else { 0.0 };
        (m, v / n)
    };
    let (ma, sa) = mv(a);
    let (mb, sb) = mv(b);
    let se = (sa + sb).sqrt();
    let diff = ma - mb;
    if se == 0.0 || !se.is_finite() {
        if diff.abs() <= 1e-12 * (ma.abs() + mb.abs()).max(1e-300) {
            0.0
        } else {
            diff.signum() * f64::INFINITY
        }
    } else {
        diff / se
    }
}

/// One setting's comparison.
#[derive(Debug, Clone)]
pub struct SettingComparison {
    pub num_carriers: u32,
    pub p_new_de: f64,
    pub hazard: f64,
    pub kappa: f64,
    pub ours_mean: [f64; 9],
    pub reference_mean: [f64; 9],
    pub t: [f64; 9],
}

/// Run our simulator on every setting of `reference` with `seeds` (independent of the
/// reference's own), everything else from `base`, and compare.
pub fn validate(
    reference: &[ReferenceRun],
    base: &Config,
    seeds: &[u64],
    jobs: usize,
    mut progress: impl FnMut(usize, usize) -> ControlFlow<()>,
) -> Result<Vec<SettingComparison>> {
    let mut settings: Vec<(u32, f64, f64, f64)> = Vec::new();
    for r in reference {
        let s = (r.num_carriers, r.p_new_de, r.hazard, r.kappa);
        if !settings.contains(&s) {
            settings.push(s);
        }
    }
    crate::sweep::check_run_count(settings.len() as u128 * seeds.len() as u128)?;
    let mut configs = Vec::new();
    for &(c, p, h, k) in &settings {
        let mut cfg = base.clone();
        cfg.num_carriers = c;
        cfg.p_new_de = p;
        cfg.hazard = h;
        cfg.kappa = k;
        cfg.validate()?;
        configs.push(cfg);
    }
    let total = configs.len() * seeds.len();
    let task = |i: usize| RunTask { config: &configs[i / seeds.len()], seed: seeds[i % seeds.len()] };
    let mut results: Vec<Option<Summary>> = vec![None; total];
    let mut failure: Option<Error> = None;
    let mut done = 0;
    let outcome = run_parallel(total, jobs, task, |event| {
        if let Some((i, r)) = event {
            done += 1;
            match r {
                Ok(s) => results[i] = Some(s),
                Err(e) => {
                    failure = Some(e);
                    return ControlFlow::Break(());
                }
            }
        }
        progress(done, total)
    });
    if let Some(e) = failure {
        return Err(e);
    }
    outcome?;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let per = seeds.len();
    Ok(settings
        .iter()
        .enumerate()
        .map(|(si, &(c, p, h, k))| {
            let ours: Vec<&Summary> =
                results[si * per..(si + 1) * per].iter().map(|s| s.as_ref().expect("run done")).collect();
            let refs: Vec<&ReferenceRun> =
                reference.iter().filter(|r| (r.num_carriers, r.p_new_de, r.hazard, r.kappa) == (c, p, h, k)).collect();
            let mut cmp = SettingComparison {
                num_carriers: c,
                p_new_de: p,
                hazard: h,
                kappa: k,
                ours_mean: [0.0; 9],
                reference_mean: [0.0; 9],
                t: [0.0; 9],
            };
            for (m, name) in COMPARED.iter().enumerate() {
                let a: Vec<f64> = ours.iter().map(|s| s.get(name).expect("metric")).collect();
                let b: Vec<f64> = refs.iter().map(|r| r.values[m]).collect();
                cmp.ours_mean[m] = mean(&a);
                cmp.reference_mean[m] = mean(&b);
                cmp.t[m] = welch_t(&a, &b);
            }
            cmp
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_t_matches_hand_computation() {
        // a: mean 2, var 1 (n 3); b: mean 5, var 4 (n 3): t = -3 / sqrt(1/3 + 4/3).
        let t = welch_t(&[1.0, 2.0, 3.0], &[3.0, 5.0, 7.0]);
        assert!((t - (-3.0 / (5.0f64 / 3.0).sqrt())).abs() < 1e-12);
        assert_eq!(welch_t(&[5000.0, 5000.0], &[5000.0, 5000.0]), 0.0);
        assert_eq!(welch_t(&[1.0, 1.0], &[2.0, 2.0]), f64::NEG_INFINITY);
    }

    #[test]
    fn reads_the_calibration_table() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/reference/netlogo_runs_calibration.csv");
        if !path.exists() {
            // Outside CI a checkout may lack shared/; in CI the fidelity check must run.
            assert!(std::env::var_os("CI").is_none(), "CI: the reference table {} is missing", path.display());
            eprintln!("skipping: {} not present", path.display());
            return;
        }
        let runs = read_behaviorspace(&path).unwrap();
        assert_eq!(runs.len(), 1280);
        assert_eq!(
            (runs[0].num_carriers, runs[0].p_new_de, runs[0].hazard, runs[0].kappa, runs[0].seed),
            (10, 0.02, 0.1, 0.5, 1)
        );
        assert_eq!(runs[0].values[0], 5000.0);
    }
}
