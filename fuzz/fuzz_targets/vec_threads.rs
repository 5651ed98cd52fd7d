//! The vector of worlds on one thread and on two, on any config the fuzzer's bytes make
//! (`xsycon_fuzz::overrides`), with the same actions (some invalid) in either turn mode:
//! every observation, reward, end flag, final observation and error must be the same, bit
//! for bit, whatever the thread count.
#![no_main]

use arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;
use xsycon_core::env::{observation_size, VecWorlds};
use xsycon_core::{Config, Turns};
use xsycon_fuzz::overrides;

/// What a step gave the caller: every buffer as bits, or the error.
type Seen = std::result::Result<Vec<u64>, String>;

struct Run {
    worlds: VecWorlds,
    obs: Vec<f32>,
    acting: Vec<i64>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl Run {
    fn new(cfg: &Config, n: usize, seed: u64, threads: usize) -> Option<Run> {
        let worlds = VecWorlds::new(cfg.clone(), n, seed, threads).ok()?;
        let (c, d) = (cfg.num_carriers as usize, observation_size(cfg));
        let sequential = cfg.env.turns == Turns::Sequential;
        let mut run = Run {
            worlds,
            obs: vec![0.0; if sequential { n * d } else { n * c * d }],
            acting: vec![0; n],
            rewards: vec![0.0; n * c],
            terminated: vec![false; n * c],
            truncated: vec![false; n * c],
        };
        let reset = if sequential {
            run.worlds.reset_turns(Some(seed), &mut run.obs, &mut run.acting)
        } else {
            run.worlds.reset(Some(seed), &mut run.obs)
        };
        reset.ok()?;
        Some(run)
    }

    fn step(&mut self, actions: &[i64], sequential: bool) -> Seen {
        let r = if sequential {
            self.worlds
                .turn_step(
                    actions,
                    &mut self.obs,
                    &mut self.acting,
                    &mut self.rewards,
                    &mut self.terminated,
                    &mut self.truncated,
                )
                .map(|_| ())
        } else {
            self.worlds.step(actions, &mut self.obs, &mut self.rewards, &mut self.terminated, &mut self.truncated)
        };
        r.map_err(|e| e.to_string())?;
        let mut bits: Vec<u64> = self.obs.iter().chain(&self.rewards).map(|v| v.to_bits() as u64).collect();
        bits.extend(self.terminated.iter().chain(&self.truncated).map(|&b| b as u64));
        bits.extend(self.acting.iter().map(|&a| a as u64));
        for w in 0..self.worlds.num_worlds() {
            if let Some(f) = self.worlds.final_observation(w) {
                bits.extend(f.iter().map(|v| v.to_bits() as u64));
            }
            if let Some((summary, _)) = self.worlds.finished(w) {
                bits.extend(format!("{summary:?}").bytes().map(u64::from));
            }
        }
        Ok(bits)
    }
}

fn compare(u: &mut Unstructured) -> Result<()> {
    let table = overrides(u)?;
    let Ok(cfg) = Config::from_table(table.clone()) else { return Ok(()) };
    if cfg.num_patches() > 32 * 32 || cfg.num_carriers > 64 {
        return Ok(());
    }
    let n = u.int_in_range(1..=3)?;
    let seed: u64 = u.arbitrary()?;
    let sequential = cfg.env.turns == Turns::Sequential;
    let (Some(mut one), Some(mut two)) = (Run::new(&cfg, n, seed, 1), Run::new(&cfg, n, seed, 2)) else {
        return Ok(());
    };
    let per_step = if sequential { n } else { n * cfg.num_carriers as usize };
    for _ in 0..u.int_in_range(1..=60)? {
        let actions: Vec<i64> = (0..per_step)
            .map(|_| if u.ratio(1, 300)? { u.arbitrary() } else { u.int_in_range(0..=6) })
            .collect::<Result<_>>()?;
        let (a, b) = (one.step(&actions, sequential), two.step(&actions, sequential));
        assert!(a == b, "one thread and two differ on\n{table}");
    }
    Ok(())
}

fuzz_target!(|data: &[u8]| {
    let _ = compare(&mut Unstructured::new(data));
});
