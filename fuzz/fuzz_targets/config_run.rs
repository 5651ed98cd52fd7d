//! A config built from the fuzzer's bytes (`xsycon_fuzz::overrides`), then, if it is
//! accepted and small, a run of it through the simulation and the environment with
//! actions from the same bytes. The property: an error, never a panic (a panic here would
//! abort the Python process that called the core), and finite observations and rewards.
#![no_main]

use arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use toml::Table;
use xsycon_core::env::{observation_size, EnvWorld, STATE_CHANNELS};
use xsycon_core::{Config, Simulation, Turns};
use xsycon_fuzz::{overrides, FLOATS};

fn exercise(u: &mut Unstructured) -> Result<()> {
    let table = overrides(u)?;
    let Ok(cfg) = Config::from_table(table.clone()) else { return Ok(()) };
    // What a failure below was run with, for its report.
    let case = format!("overrides:\n{table}");
    // The written config reads back as the same config.
    let again: Table = cfg.to_toml().parse().expect("a config's TOML parses");
    assert_eq!(Config::from_table(again).expect("a config's TOML is a valid config"), cfg);
    if cfg.num_patches() > 32 * 32 || cfg.num_carriers > 64 {
        return Ok(());
    }
    let seed: u64 = u.arbitrary()?;
    let ticks = u.int_in_range(1..=120)?;
    match u.int_in_range(0..=2)? {
        0 => {
            let Ok(mut sim) = Simulation::new(cfg, seed, true) else { return Ok(()) };
            for _ in 0..ticks {
                if sim.ended().is_some() {
                    break;
                }
                sim.step();
            }
            let _ = (sim.summary(), sim.scenario_metrics(), sim.events().map(|e| e.len()));
        }
        _ => {
            let c = cfg.num_carriers as usize;
            let d = observation_size(&cfg);
            let n = cfg.num_patches();
            let sequential = cfg.env.turns == Turns::Sequential;
            let Ok(mut world) = EnvWorld::new(cfg, seed) else { return Ok(()) };
            let mut obs = vec![0f32; c * d];
            let mut state = vec![0f32; STATE_CHANNELS.len() * n];
            let mut rewards = vec![0f32; c];
            for _ in 0..ticks {
                world.write_observations(&mut obs).expect("the buffer has the size asked for");
                assert!(obs.iter().all(|v| v.is_finite()), "an observation is not finite: {obs:?}\n{case}");
                if u.ratio(1, 20)? {
                    world.write_state(&mut state).expect("the buffer has the size asked for");
                }
                if u.ratio(1, 30)? {
                    let _ = world.set_placed_beacon(u.arbitrary()?, u.arbitrary()?, *u.choose(FLOATS)?);
                }
                let end = if sequential {
                    let action = if u.ratio(1, 50)? { u.arbitrary()? } else { u.int_in_range(0..=6)? };
                    match world.turn(action, &mut rewards) {
                        Ok(e) => e.end.terminated || e.end.truncated,
                        Err(_) => continue,
                    }
                } else {
                    let actions: Vec<i64> = (0..c)
                        .map(|_| if u.ratio(1, 200)? { u.arbitrary() } else { u.int_in_range(0..=6) })
                        .collect::<Result<_>>()?;
                    let stepped = if u.ratio(1, 4)? {
                        let carrier = if u.ratio(1, 20)? { u.arbitrary()? } else { u.choose_index(c)? };
                        world.step_among_greedy(carrier, actions[0], &mut rewards)
                    } else {
                        world.step(&actions, &mut rewards)
                    };
                    match stepped {
                        Ok(e) => e.terminated || e.truncated,
                        Err(_) => continue,
                    }
                };
                assert!(rewards.iter().all(|v| v.is_finite()), "a reward is not finite: {rewards:?}\n{case}");
                if end {
                    let reseed = if u.arbitrary()? { Some(u.arbitrary()?) } else { None };
                    world.reset(reseed).expect("a world that started resets");
                }
            }
            let _ = world.summary();
        }
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = exercise(&mut Unstructured::new(data));
});
