//! Each rule of SPEC against its own formula, on small hand-built worlds.

use super::*;

/// The phases and turns the tests drive one at a time, reached through the components.
impl Simulation {
    pub(super) fn greedy_turn(&mut self, i: usize) {
        let (fleet, mut cx) = self.turn_context();
        fleet.greedy_turn(i, &mut cx);
    }
    pub(super) fn action_turn(&mut self, i: usize, action: Action) {
        let (fleet, mut cx) = self.turn_context();
        fleet.action_turn(i, action, &mut cx);
    }
    pub(super) fn push_demand(&mut self, patch: usize, required: u32) -> usize {
        self.demands.push(&self.torus, patch, required, self.ticks, &mut self.metrics)
    }
    pub(super) fn hazard_event(&mut self) {
        self.hazards.event(&self.cfg, &mut self.fields.hz, &mut self.rng, None);
    }
    pub(super) fn end_demand(&mut self, k: usize, missed: bool) {
        self.demands.end(k, self.ticks, missed, &mut self.metrics);
    }
    pub(super) fn clear_credit(&mut self) {
        self.metrics.clear_credit();
    }
}

/// A quiet world: no hazards, no demands, no arrivals, no hazard events, no noise.
pub(super) fn quiet(carriers: u32) -> Simulation {
    let over: toml::Table = format!(
        "num_carriers = {carriers}\nhazard = 0.0\ninitial_des = 0\np_new_de = 0.0\np_hazard_change = 0.0\ntie_noise = 0.0"
    )
    .parse()
    .unwrap();
    let cfg = Config::from_table(over).unwrap();
    Simulation::new(cfg, 7, true).unwrap()
}

pub(super) fn place(sim: &mut Simulation, i: usize, x: f64, y: f64, heading: f64) {
    sim.place_for_test(i, x, y, heading);
}

/// Park carriers far from the action (spread along y = -12).
pub(super) fn park_all(sim: &mut Simulation) {
    for i in 0..sim.fleet.carriers.len() {
        place(sim, i, -15.0 + 3.0 * i as f64, -12.0, 0.0);
    }
}

pub(super) fn set_blocked(sim: &mut Simulation, px: i32, py: i32) {
    let p = sim.torus.index(px, py);
    sim.hazards.blocked[p] = true;
    sim.hazards.n_blocked += 1;
    sim.fleet.set_obstructed(&sim.torus, &sim.hazards.blocked);
}

pub(super) fn add_demand(sim: &mut Simulation, px: i32, py: i32, required: u32) -> usize {
    let patch = sim.torus.index(px, py);
    sim.push_demand(patch, required)
}

pub(super) fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn urgency_grows_and_is_clamped() {
    let mut sim = quiet(1);
    add_demand(&mut sim, 0, 0, 60);
    for _ in 0..3 {
        sim.update_urgency();
    }
    assert!(close(sim.demands.active[0].urgency, 3.0 * 0.05));
    for _ in 0..1000 {
        sim.update_urgency();
    }
    assert_eq!(sim.demands.active[0].urgency, sim.cfg.u_max);
}

#[test]
fn demand_source_is_reseeded_then_capped() {
    let mut sim = quiet(1);
    park_all(&mut sim);
    sim.fields.de.fill(0.0);
    sim.cfg.diff_de = 0.0;
    sim.cfg.decay_de = 0.0;
    sim.cfg.leak_de = 0.0;
    let k = add_demand(&mut sim, 3, 4, 60);
    sim.demands.active[k].urgency = 2.0;
    sim.update_fields(false);
    let p = sim.torus.index(3, 4);
    assert!(close(sim.fields.de[p], 1.0 + 0.3 * 2.0), "s0 + alpha u");
    sim.demands.active[k].beacon = true;
    sim.update_fields(false);
    assert!(close(sim.fields.de[p], 2.0 * 1.6 + 4.0), "plus beacon_bonus");
    for _ in 0..10 {
        sim.update_fields(false);
    }
    assert_eq!(sim.fields.de[p], 25.0, "capped at de_cap");
    sim.cfg.de_cap = 0.0;
    sim.update_fields(false);
    assert!(sim.fields.de[p] > 25.0, "de_cap = 0 means no cap");
}

#[test]
fn hazard_field_is_reseeded_on_blocked_patches_and_decays_elsewhere() {
    let mut sim = quiet(1);
    park_all(&mut sim);
    sim.cfg.diff_hz = 0.0;
    set_blocked(&mut sim, 0, 0);
    let (b, f) = (sim.torus.index(0, 0), sim.torus.index(5, 5));
    sim.fields.hz[f] = 2.0;
    sim.update_fields(false);
    assert_eq!(sim.fields.hz[b], 12.0);
    assert!(close(sim.fields.hz[f], 2.0 * 0.99));
}

#[test]
fn field_update_conserves_mass_without_decay() {
    for diffusion in ["moore8", "vonneumann4"] {
        // de_cap = 0: no cap, so the balance must hold exactly, with beaconed demands too.
        let over: toml::Table =
            format!("decay_de = 0.0\nleak_de = 0.0\nde_cap = 0.0\ndiffusion = \"{diffusion}\"").parse().unwrap();
        let mut sim = Simulation::new(Config::from_table(over).unwrap(), 3, false).unwrap();
        for _ in 0..50 {
            sim.step();
        }
        let before: f64 = sim.fields.de.iter().sum();
        let added: f64 = sim
            .demands
            .active
            .iter()
            .map(|d| {
                sim.cfg.s0
                    + sim.cfg.alpha * (d.urgency + sim.cfg.u_growth).min(sim.cfg.u_max)
                    + if d.beacon { sim.cfg.beacon_bonus } else { 0.0 }
            })
            .sum();
        assert!(sim.demands.active.iter().any(|d| d.beacon), "a beaconed demand is part of the balance");
        sim.update_urgency();
        sim.update_fields(false);
        let after: f64 = sim.fields.de.iter().sum();
        assert!((after - before - added).abs() < 1e-9 * after, "{diffusion}: {before} + {added} != {after}");
    }
}

#[test]
fn service_by_several_carriers_and_one_carrier_for_two_demands() {
    let mut sim = quiet(3);
    park_all(&mut sim);
    let a = add_demand(&mut sim, 0, 0, 60);
    let b = add_demand(&mut sim, 3, 0, 60);
    place(&mut sim, 0, 1.5, 0.0, 0.0); // 1.5 from both demands: serves both
    place(&mut sim, 1, 0.0, 2.0, 0.0); // exactly service_radius from a
    place(&mut sim, 2, 0.0, -2.01, 0.0); // just outside
    sim.ticks = 5;
    sim.service();
    assert!(close(sim.demands.active[a].remaining, 58.0));
    assert!(close(sim.demands.active[b].remaining, 59.0));
    assert_eq!((sim.demands.active[a].t_first, sim.demands.active[a].beacon), (5, true));
    assert!(
        close(sim.metrics.credit.work[0], 2.0)
            && close(sim.metrics.credit.work[1], 1.0)
            && sim.metrics.credit.work[2] == 0.0
    );
    // Completion: remaining reaches zero; TTFR and TiS from t_create = 0.
    sim.demands.active[a].remaining = 2.0;
    sim.ticks = 9;
    sim.service();
    assert_eq!(sim.metrics.served, 1);
    let rec = &sim.events().unwrap()[0];
    assert_eq!((rec.ttfr, rec.latency, rec.missed, rec.t_done), (5, 9, false, 9));
    assert!(close(sim.metrics.credit.completions[0], 0.5) && close(sim.metrics.credit.completions[1], 0.5));
    assert!(!sim.demands.has_demand[sim.torus.index(0, 0)]);
    assert_eq!(sim.demands.active.len(), 1);
}

#[test]
fn demands_older_than_the_cutoff_are_missed() {
    let mut sim = quiet(1);
    park_all(&mut sim);
    add_demand(&mut sim, 0, 0, 60);
    sim.ticks = 700;
    sim.service();
    assert_eq!(sim.metrics.missed, 0, "age 700 is not yet over the cutoff");
    sim.ticks = 701;
    sim.service();
    assert_eq!((sim.metrics.missed, sim.demands.active.len()), (1, 0));
    let rec = &sim.events().unwrap()[0];
    assert_eq!((rec.ttfr, rec.latency, rec.missed), (-1, 701, true));
    let s = sim.summary();
    assert_eq!(s.mean_ttfr, -1.0, "no contact: TTFR not recorded");
    assert_eq!(s.mean_latency, 701.0);
}

#[test]
fn run_ends_at_max_ticks_or_quota() {
    let over: toml::Table = "max_ticks = 123\nde_quota = 0".parse().unwrap();
    let s = Simulation::new(Config::from_table(over).unwrap(), 1, false).unwrap().run();
    assert_eq!(s.ticks, 123);
    let over: toml::Table = "de_quota = 5\np_new_de = 0.2".parse().unwrap();
    let mut sim = Simulation::new(Config::from_table(over).unwrap(), 1, false).unwrap();
    let s = sim.run();
    assert_eq!(s.served + s.missed, 5);
    assert_eq!(sim.ended(), Some(EndReason::Quota));
    assert!(s.ticks < 5000);
    assert!(close(s.service_throughput, s.served as f64 / s.ticks as f64));
}

#[test]
fn mark_missed_variant_counts_active_demands_as_missed() {
    let base = "max_ticks = 50\np_new_de = 0.2\nnum_carriers = 2";
    let report = Simulation::new(Config::from_table(base.parse().unwrap()).unwrap(), 4, false).unwrap().run();
    let over: toml::Table = format!("{base}\nrun_end = \"mark_missed\"").parse().unwrap();
    let mut sim = Simulation::new(Config::from_table(over).unwrap(), 4, false).unwrap();
    let marked = sim.run();
    let active_at_end = report.spawned - report.served - report.missed;
    assert!(active_at_end > 0);
    assert_eq!(marked.missed, report.missed + active_at_end);
    assert!(sim.demands().is_empty());
}

#[test]
fn coverage_entropy_is_within_its_bounds() {
    for (c, seed) in [(1, 1), (25, 2), (100, 3)] {
        let over: toml::Table = format!("num_carriers = {c}\nmax_ticks = 300").parse().unwrap();
        let s = Simulation::new(Config::from_table(over).unwrap(), seed, false).unwrap().run();
        assert!(s.coverage_entropy > 0.0 && s.coverage_entropy <= (256f64).ln() + 1e-12, "{}", s.coverage_entropy);
    }
    let sim = quiet(1);
    assert_eq!(sim.summary().coverage_entropy, 0.0, "no visits yet");
}

#[test]
fn hazard_events_revert_toward_the_target() {
    let over: toml::Table = "hazard = 0.2\np_hazard_change = 0.0".parse().unwrap();
    let mut sim = Simulation::new(Config::from_table(over).unwrap(), 5, false).unwrap();
    let n = sim.torus.num_patches() as f64;
    assert_eq!(sim.hazards.n_blocked as f64, (n * 0.12 + 0.5).floor(), "setup blocks round(0.6 f* N)");
    let mut last_gap = 0.2 - sim.hazards.n_blocked as f64 / n;
    let initially = sim.hazards.blocked.clone();
    for _ in 0..200 {
        let before = sim.hazards.n_blocked as f64;
        let gap = 0.2 - before / n;
        sim.hazard_event();
        let flips = ((gap.abs() * 0.05 * n + 0.5).floor()).max(1.0);
        let expect = if gap > 0.0 { before + flips } else { before - flips };
        assert_eq!(sim.hazards.n_blocked as f64, expect);
        assert_eq!(sim.hazards.blocked.iter().filter(|&&b| b).count(), sim.hazards.n_blocked);
        last_gap = 0.2 - sim.hazards.n_blocked as f64 / n;
    }
    assert!(last_gap.abs() <= 1.0 / n + 1e-12, "oscillates within one patch of the target: {last_gap}");
    // Patches the events blocked carry hz_source; those they unblocked are cleared.
    for (p, (&now, &before)) in sim.hazards.blocked.iter().zip(&initially).enumerate() {
        if now && !before {
            assert_eq!(sim.fields.hz[p], 12.0);
        }
        if before && !now {
            assert_eq!(sim.fields.hz[p], 0.0);
        }
    }
}

#[test]
fn same_seed_same_run_bit_for_bit() {
    let cfg = Config::default();
    let a = Simulation::new(cfg.clone(), 11, true).unwrap();
    let mut b = a.clone();
    let mut a = a;
    assert_eq!(a.run(), b.run());
    assert_eq!(a.events(), b.events());
    let c = Simulation::new(cfg, 12, false).unwrap().run();
    assert_ne!(a.summary(), c);
}

#[test]
fn required_time_is_60_plus_uniform_0_to_59() {
    let mut sim = quiet(1);
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..3000 {
        sim.create_demand();
        let d = sim.demands.active.pop().unwrap();
        sim.demands.has_demand[d.patch as usize] = false;
        assert_eq!(d.remaining, d.required_time as f64);
        seen.insert(d.required_time);
    }
    // 3000 draws of 60 values: each is seen with probability 1 - (59/60)^3000 > 1 - 1e-21.
    assert_eq!(seen.iter().copied().collect::<Vec<_>>(), (60..=119).collect::<Vec<_>>());
}

#[test]
fn new_demands_go_to_free_patches_only() {
    let mut sim = quiet(1);
    let n = sim.torus.num_patches();
    // Block every patch but three; put a demand on one of those: the next two demands
    // must take the other two, and a fourth finds no patch at all.
    let free: Vec<usize> = vec![5, 500, 1000];
    for p in 0..n {
        if !free.contains(&p) {
            sim.hazards.blocked[p] = true;
        }
    }
    let (fx, fy) = sim.torus.coords(free[0]);
    add_demand(&mut sim, fx, fy, 60);
    sim.create_demand();
    sim.create_demand();
    let mut patches: Vec<usize> = sim.demands.active.iter().map(|d| d.patch as usize).collect();
    patches.sort();
    assert_eq!(patches, free);
    sim.create_demand();
    assert_eq!(sim.demands.active.len(), 3, "no free patch: nothing happens");
    assert_eq!(sim.metrics.spawned, 3);
}

#[test]
fn arrivals_stop_at_max_active_des() {
    let over: toml::Table =
        "num_carriers = 1\nhazard = 0.0\ninitial_des = 0\np_new_de = 1.0\nmax_active_des = 3\nservice_rate = 0.0"
            .parse()
            .unwrap();
    let mut sim = Simulation::new(Config::from_table(over).unwrap(), 5, false).unwrap();
    // No service (rate 0), no misses yet: every tick with fewer than 3 active demands adds one.
    for t in 1..=20u32 {
        sim.step();
        assert_eq!((sim.metrics.spawned, sim.demands.active.len() as u32), (t.min(3), t.min(3)), "tick {t}");
    }
    // One demand ends: the next tick adds one again.
    sim.end_demand(0, true);
    sim.demands.active.retain(|d| d.t_create != u32::MAX);
    sim.step();
    assert_eq!((sim.metrics.spawned, sim.demands.active.len()), (4, 3));
}

#[test]
fn coverage_bins_follow_spec_9() {
    // 33 wide: bin width 33/16 = 2.0625; pxcor -16 -> bin 0, -14 -> 0, -13 -> 1, 16 -> 15.
    let sim = quiet(1);
    let bin = |px: i32, py: i32| sim.metrics.coverage.bin_of_patch[sim.torus.index(px, py)] as usize;
    for (px, ix) in [(-16, 0), (-14, 0), (-13, 1), (0, 7), (14, 14), (15, 15), (16, 15)] {
        let expected = ((px + 16) as f64 / (33.0 / 16.0)).floor() as usize;
        assert_eq!(expected, ix, "the table above is SPEC 9's formula");
        assert_eq!(bin(px, -16), ix, "x bin of pxcor {px}");
        assert_eq!(bin(-16, px), ix * 16, "y bin of pycor {px}");
    }
}

#[test]
fn field_var_is_the_sample_variance_of_phi_de() {
    let mut sim = quiet(1);
    add_demand(&mut sim, 0, 0, 60);
    sim.update_urgency();
    sim.update_fields(false);
    let n = sim.fields.de.len() as f64;
    let mean = sim.fields.de.iter().sum::<f64>() / n;
    let var = sim.fields.de.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let before = sim.metrics.tally.clone();
    sim.sample_statistics();
    assert!(close(sim.metrics.tally.field_mean_sum - before.field_mean_sum, mean));
    assert!(
        (sim.metrics.tally.field_var_sum - before.field_var_sum - var).abs() < 1e-12 * var.max(1.0),
        "n - 1, not n"
    );
}

#[test]
fn tick_credit_splits_work_and_completions_among_the_servers() {
    let mut sim = quiet(3);
    park_all(&mut sim);
    // Two carriers within service_radius of a demand needing 2 units: both work 1, it
    // completes this tick, each gets half the completion; the third carrier gets nothing.
    add_demand(&mut sim, 0, 0, 2);
    place(&mut sim, 0, 1.0, 0.0, 0.0);
    place(&mut sim, 1, -1.0, 0.0, 0.0);
    sim.clear_credit();
    sim.service();
    let c = sim.credit();
    assert_eq!((c.work.clone(), c.completions.clone()), (vec![1.0, 1.0, 0.0], vec![0.5, 0.5, 0.0]));
    assert_eq!((c.served, c.missed), (1, 0));
    // A move is credited once per unit move, a blocked move not at all.
    sim.clear_credit();
    sim.action_turn(2, Action::North);
    set_blocked(&mut sim, 2, 0);
    sim.action_turn(0, Action::East);
    assert_eq!(sim.credit().moves, vec![0, 0, 1]);
}

#[test]
fn coverage_entropy_is_minus_sum_p_ln_p_of_the_visits() {
    // One carrier standing still for 3 ticks, then moved to another bin for 1: visits
    // 3 and 1, p = 3/4, 1/4.
    let mut sim = quiet(1);
    place(&mut sim, 0, -16.0, -16.0, 0.0);
    for _ in 0..3 {
        sim.action_turn(0, Action::Stay);
    }
    place(&mut sim, 0, 16.0, 16.0, 0.0);
    sim.action_turn(0, Action::Stay);
    let h = -(0.75f64 * 0.75f64.ln() + 0.25 * 0.25f64.ln());
    assert!(close(sim.summary().coverage_entropy, h), "{} vs {h}", sim.summary().coverage_entropy);
    assert_eq!(sim.metrics.coverage.counts[0], 3);
    assert_eq!(sim.metrics.coverage.counts[255], 1);
}
