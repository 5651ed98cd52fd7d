//! SPEC 7 and the placement of SPEC 3.4 against their rules, on small hand-built worlds:
//! the greedy choice, separation and sidestep, wander, the policy actions, the turn order.

use super::tests::{close, park_all, place, quiet, set_blocked};
use super::*;

#[test]
fn greedy_moves_to_the_best_neighbour_and_advances_one_unit() {
    let mut sim = quiet(1);
    place(&mut sim, 0, 0.3, 0.2, 0.0);
    sim.fields.de.fill(0.0);
    sim.fields.hz.fill(0.0);
    let east = sim.torus.index(1, 0);
    sim.fields.de[east] = 1.0;
    sim.greedy_turn(0);
    // Faces the centre of (1, 0) from (0.3, 0.2) and moves one unit along that line.
    let (dx, dy) = (0.7f64, -0.2f64);
    let n = dx.hypot(dy);
    let c = sim.fleet.carriers[0];
    assert!(close(c.x, 0.3 + dx / n) && close(c.y, 0.2 + dy / n), "{c:?}");
    assert!(close(c.heading(), dx.atan2(dy).to_degrees()));
    assert_eq!(c.energy, 1);
    assert_eq!(sim.metrics.coverage.counts.iter().sum::<u64>(), 1, "coverage bumped once, before the move");
}

#[test]
fn hazard_penalty_and_crowd_penalty_change_the_argmax() {
    let mut sim = quiet(3);
    park_all(&mut sim);
    place(&mut sim, 0, 0.0, 0.0, 0.0);
    sim.fields.de.fill(0.0);
    sim.fields.hz.fill(0.0);
    let (north, east) = (sim.torus.index(0, 1), sim.torus.index(1, 0));
    sim.fields.de[north] = 1.0;
    sim.fields.de[east] = 0.9;
    // Two carriers standing on the north patch: 1.0 - 2 x 0.15 = 0.7 < 0.9.
    place(&mut sim, 1, -0.3, 1.3, 0.0);
    place(&mut sim, 2, 0.3, 1.3, 0.0);
    sim.greedy_turn(0);
    assert_eq!(sim.fleet.carriers[0].patch as usize, east, "crowd penalty sends it east");
    // Hazard: with kappa 0.5, phi_hz 0.4 on east makes it 0.9 - 0.2 = 0.7 < 0.75 (west).
    let mut sim = quiet(1);
    place(&mut sim, 0, 0.0, 0.0, 0.0);
    sim.fields.de.fill(0.0);
    sim.fields.hz.fill(0.0);
    let (east, west) = (sim.torus.index(1, 0), sim.torus.index(-1, 0));
    sim.fields.de[east] = 0.9;
    sim.fields.hz[east] = 0.4;
    sim.fields.de[west] = 0.75;
    sim.greedy_turn(0);
    assert_eq!(sim.fleet.carriers[0].patch as usize, west);
}

#[test]
fn blocked_neighbours_are_never_candidates() {
    let mut sim = quiet(1);
    place(&mut sim, 0, 0.0, 0.0, 0.0);
    sim.fields.de.fill(0.0);
    sim.fields.hz.fill(0.0);
    let north = sim.torus.index(0, 1);
    sim.fields.de[north] = 5.0;
    set_blocked(&mut sim, 0, 1);
    let south = sim.torus.index(0, -1);
    sim.fields.de[south] = 0.1;
    sim.greedy_turn(0);
    assert_eq!(sim.fleet.carriers[0].patch as usize, south);
}

#[test]
fn separation_sidesteps_by_the_sidestep_angle() {
    let mut sim = quiet(2);
    park_all(&mut sim);
    place(&mut sim, 0, 0.0, 0.0, 90.0);
    place(&mut sim, 1, 0.5, 0.5, 0.0); // distance 0.707 <= 0.8
    assert!(sim.crowded(0));
    sim.greedy_turn(0);
    let c = sim.fleet.carriers[0];
    let h = c.heading();
    assert!(close(h, 120.0) || close(h, 60.0), "turned +-30 from 90: {h}");
    assert!(close(c.x, h.to_radians().sin()) && close(c.y, h.to_radians().cos()), "advanced one unit: {c:?}");
    // Just outside the radius: not crowded.
    place(&mut sim, 1, 0.0, 0.81, 0.0);
    place(&mut sim, 0, 0.0, 0.0, 0.0);
    assert!(!sim.crowded(0));
    place(&mut sim, 1, 0.0, 0.8, 0.0);
    assert!(sim.crowded(0), "distance <= radius counts");
    // Across the seam of the torus.
    place(&mut sim, 0, 16.4, 0.0, 0.0);
    place(&mut sim, 1, -16.3, 0.0, 0.0);
    assert!(sim.crowded(0));
}

#[test]
fn sidestep_into_a_blocked_patch_only_turns() {
    let mut sim = quiet(2);
    park_all(&mut sim);
    place(&mut sim, 0, 0.0, 0.0, 0.0);
    place(&mut sim, 1, 0.2, -0.2, 0.0);
    // Block the patches 30 degrees either side of north, one unit ahead.
    set_blocked(&mut sim, 0, 1);
    set_blocked(&mut sim, 1, 1);
    set_blocked(&mut sim, -1, 1);
    sim.greedy_turn(0);
    let c = sim.fleet.carriers[0];
    assert_eq!((c.x, c.y, c.energy), (0.0, 0.0, 0));
    assert!(close(c.heading(), 30.0) || close(c.heading(), 330.0));
}

#[test]
fn boxed_in_carrier_wanders_with_wander_prob_or_stays() {
    for (prob, expect_turn) in [(0.0, false), (1.0, true)] {
        let mut sim = quiet(1);
        sim.cfg.wander_prob = prob;
        place(&mut sim, 0, 0.0, 0.0, 0.0);
        for (dx, dy) in crate::torus::DIRECTIONS {
            set_blocked(&mut sim, dx, dy);
        }
        sim.greedy_turn(0);
        let c = sim.fleet.carriers[0];
        let h = c.heading();
        if expect_turn {
            assert!([270.0, 315.0, 45.0, 90.0].iter().any(|&t| close(h, t)), "wander turn: {h}");
            // A 45-degree turn reaches a free diagonal patch; a 90-degree one a blocked neighbour.
            let moved = c.energy == 1;
            assert_eq!(moved, close(h, 45.0) || close(h, 315.0));
        } else {
            assert_eq!((c.x, c.y, h, c.energy), (0.0, 0.0, 0.0, 0));
        }
    }
}

#[test]
fn setup_places_carriers_on_free_patches_one_unit_apart() {
    for origin in [false, true] {
        let over: toml::Table =
            format!("num_carriers = 100\nhazard = 0.28\ncarriers_start_at_origin = {origin}").parse().unwrap();
        let sim = Simulation::new(Config::from_table(over).unwrap(), 9, false).unwrap();
        let cs = sim.carriers();
        for (i, a) in cs.iter().enumerate() {
            assert!(!sim.hazards.blocked[sim.torus.patch_of(a.x, a.y)]);
            for b in &cs[i + 1..] {
                assert!(sim.torus.distance(a.x, a.y, b.x, b.y) > 1.0);
            }
        }
    }
}

#[test]
fn origin_placement_keeps_all_but_the_last_carrier_away_from_the_origin() {
    // With the reference model's rule, carriers still waiting at the origin block points
    // within 1.0 of it: only the last carrier placed may land there. Without the rule,
    // over many seeds some earlier carrier lands within 1.0 of the origin.
    let near = |origin: bool, seed: u64| -> Vec<usize> {
        let over: toml::Table =
            format!("num_carriers = 100\nhazard = 0.0\ncarriers_start_at_origin = {origin}").parse().unwrap();
        let sim = Simulation::new(Config::from_table(over).unwrap(), seed, false).unwrap();
        (0..100)
            .filter(|&i| sim.torus.distance(sim.fleet.carriers[i].x, sim.fleet.carriers[i].y, 0.0, 0.0) <= 1.0)
            .collect()
    };
    let mut plain_hits = 0;
    for seed in 0..40 {
        assert!(near(true, seed).iter().all(|&i| i == 99), "seed {seed}: {:?}", near(true, seed));
        plain_hits += near(false, seed).iter().filter(|&&i| i < 99).count();
    }
    // 99 carriers over 1089 patches, a disc of area pi: about 99 * pi / 1089 = 0.29 per seed.
    assert!(plain_hits >= 3, "without the rule carriers do land near the origin ({plain_hits})");
}

/// A carrier alone at the centre of (0, 0), heading north, on a quiet world.
fn lone(heading: f64) -> Simulation {
    let mut sim = quiet(1);
    place(&mut sim, 0, 0.0, 0.0, heading);
    sim
}

#[test]
fn action_indices_are_the_documented_table() {
    // The env's Discrete(7): 0 stay, 1-4 north/east/south/west, 5 sidestep, 6 wander.
    let table =
        [Action::Stay, Action::North, Action::East, Action::South, Action::West, Action::Sidestep, Action::Wander];
    for (k, a) in table.iter().enumerate() {
        assert_eq!(Action::from_index(k as i64), Some(*a), "action {k}");
    }
    assert_eq!((Action::from_index(-1), Action::from_index(7)), (None, None));
}

#[test]
fn each_action_moves_as_specified() {
    for (action, to) in [
        (Action::North, (0.0, 1.0)),
        (Action::East, (1.0, 0.0)),
        (Action::South, (0.0, -1.0)),
        (Action::West, (-1.0, 0.0)),
    ] {
        let mut sim = lone(45.0);
        sim.action_turn(0, action);
        let c = sim.fleet.carriers[0];
        assert!(close(c.x, to.0) && close(c.y, to.1), "{action:?}: {c:?}");
        let heading = to.0.atan2(to.1).to_degrees().rem_euclid(360.0);
        assert!(close(c.heading(), heading), "{action:?} faces its neighbour: {}", c.heading());
        assert_eq!(c.energy, 1, "{action:?}");
        assert_eq!(sim.carrier_patch(0), sim.torus.index(to.0 as i32, to.1 as i32), "index follows the carrier");
    }
    // Stay: nothing changes but the coverage count.
    let mut sim = lone(45.0);
    sim.action_turn(0, Action::Stay);
    assert_eq!(sim.fleet.carriers[0], lone(45.0).fleet.carriers[0]);
    assert_eq!(sim.metrics.coverage.counts.iter().sum::<u64>(), 1);
    // Into a blocked neighbour: the heading turns, the carrier stays, no energy is spent.
    let mut sim = lone(0.0);
    set_blocked(&mut sim, 1, 0);
    sim.action_turn(0, Action::East);
    let c = sim.fleet.carriers[0];
    assert!(close(c.x, 0.0) && close(c.y, 0.0) && close(c.heading(), 90.0) && c.energy == 0, "{c:?}");
    // Sidestep turns by +-sidestep_deg and advances; wander by one of -90, -45, 45, 90.
    let (mut seen_side, mut seen_wander) = (std::collections::BTreeSet::new(), std::collections::BTreeSet::new());
    for k in 0..200 {
        let mut sim = lone(0.0);
        sim.rng = crate::rng::dynamics(k);
        sim.action_turn(0, Action::Sidestep);
        let c = sim.fleet.carriers[0];
        let h = c.heading().round() as i64;
        assert!(h == 30 || h == 330, "sidestep heading {h}");
        assert!(close(c.x, (h as f64).to_radians().sin()) && close(c.y, (h as f64).to_radians().cos()));
        seen_side.insert(h);
        let mut sim = lone(0.0);
        sim.rng = crate::rng::dynamics(k);
        sim.action_turn(0, Action::Wander);
        let h = sim.fleet.carriers[0].heading().round() as i64;
        assert!([270, 315, 45, 90].contains(&h), "wander heading {h}");
        assert_eq!(sim.fleet.carriers[0].energy, 1);
        seen_wander.insert(h);
    }
    assert_eq!(seen_side.len(), 2, "both sidestep directions occur");
    assert_eq!(seen_wander.len(), 4, "all four wander turns occur");
}

#[test]
fn carriers_move_in_a_fresh_random_order_every_tick() {
    let mut sim = quiet(20);
    let mut orders = std::collections::BTreeSet::new();
    for _ in 0..10 {
        sim.step();
        let mut sorted = sim.fleet.order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..20).collect::<Vec<u32>>(), "a permutation of the carriers");
        orders.insert(sim.fleet.order.clone());
    }
    assert_eq!(orders.len(), 10, "a new order each tick");
}
