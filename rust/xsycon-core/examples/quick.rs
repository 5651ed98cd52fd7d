use xsycon_core::{Config, Simulation};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let c: u32 = args[1].parse().unwrap();
    let p: f64 = args[2].parse().unwrap();
    let h: f64 = args[3].parse().unwrap();
    let k: f64 = args[4].parse().unwrap();
    let mut cfg = Config::default();
    cfg.num_carriers = c;
    cfg.p_new_de = p;
    cfg.hazard = h;
    cfg.kappa = k;
    let t = std::time::Instant::now();
    let mut ticks = 0u64;
    for seed in 1..=10 {
        let s = Simulation::new(cfg.clone(), seed, false).unwrap().run();
        ticks += s.ticks as u64;
        println!(
            "{} {:.4} {:.4} {:.2} {:.2} {:.1} {:.4} {:.4} {:.4}",
            s.ticks,
            s.service_throughput,
            s.miss_rate,
            s.mean_ttfr,
            s.mean_latency,
            s.energy_per_task,
            s.coverage_entropy,
            s.field_mean,
            s.field_var
        );
    }
    eprintln!("{:.0} ticks/s", ticks as f64 / t.elapsed().as_secs_f64());
}
