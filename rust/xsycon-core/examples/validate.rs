//! Python-free fidelity check: `cargo run --release --example validate -- REFERENCE.csv [SEEDS] [JOBS]`.
use std::ops::ControlFlow;
use xsycon_core::reference::{read_behaviorspace, validate, COMPARED};
use xsycon_core::Config;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: validate REFERENCE.csv [SEEDS] [JOBS]");
    let seeds: u64 = args.get(2).map_or(10, |s| s.parse().expect("SEEDS"));
    let jobs: usize = args.get(3).map_or(2, |s| s.parse().expect("JOBS"));
    let reference = read_behaviorspace(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let seeds: Vec<u64> = (1..=seeds).collect();
    let t0 = std::time::Instant::now();
    let cmp = validate(&reference, &Config::default(), &seeds, jobs, |_, _| ControlFlow::Continue(())).unwrap();
    eprintln!("{} settings in {:.1}s", cmp.len(), t0.elapsed().as_secs_f64());
    if let Some(metric) = args.get(4) {
        let m = COMPARED.iter().position(|c| c == metric).expect("metric name");
        for c in &cmp {
            println!(
                "C={:3} p={:.2} h={:.2} k={:.1}  t={:+.2}  ours {:.4} ref {:.4}",
                c.num_carriers, c.p_new_de, c.hazard, c.kappa, c.t[m], c.ours_mean[m], c.reference_mean[m]
            );
        }
    }
    for (m, name) in COMPARED.iter().enumerate() {
        let ts: Vec<f64> = cmp.iter().map(|c| c.t[m]).collect();
        let big = ts.iter().filter(|t| t.abs() > 3.0).count();
        let mean = ts.iter().filter(|t| t.is_finite()).sum::<f64>() / ts.len() as f64;
        let worst = cmp.iter().max_by(|a, b| a.t[m].abs().total_cmp(&b.t[m].abs())).unwrap();
        println!(
            "{name:>20}  |t|>3: {big:3}  mean t: {mean:+.3}  worst: t={:+.2} at C={} p={} h={} k={} (ours {:.4} ref {:.4})",
            worst.t[m], worst.num_carriers, worst.p_new_de, worst.hazard, worst.kappa, worst.ours_mean[m], worst.reference_mean[m]
        );
    }
}
