//! Up-front memory estimates, so that a config too large for the machine is refused
//! with a message instead of aborting the process when an allocation fails.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::fleet::{Carrier, PatchSlot};
use std::mem::size_of;

/// Bytes one world holds per patch: two f64 fields, the diffusion scratch row sums, the
/// blocked and has-demand flags, the spatial index head and count, the coverage bin, and
/// the shared torus tables (4 + 9 u32 neighbour indices).
pub const BYTES_PER_PATCH: u64 = 8 + 8 + 8 + 1 + 1 + size_of::<PatchSlot>() as u64 + 2 + 4 * 13;
/// Bytes one world holds per carrier: the carrier with its patch and index link
/// (`Carrier`), its reward credit and its place in the turn order.
pub const BYTES_PER_CARRIER: u64 = size_of::<Carrier>() as u64 + 8 + 8 + 4 + 4 + 1;
/// Bytes per active demand (the demand and its log record).
pub const BYTES_PER_DEMAND: u64 = 64 + 56;

/// Bytes per patch the scenario tables of `cfg` add: walls, the movement mask, the list of
/// open patches and the wall classes (`[map]`); the buffer the
/// transport with wind writes into (`[wind]`: the wall rule alone needs none,
/// fields/transport.rs); the way home (`[battery]`); the arrival intensity kept between
/// arrivals and the draw's running sums (`[hotspots]`, demands/hotspots.rs).
pub fn scenario_bytes_per_patch(cfg: &Config) -> u64 {
    let map = cfg.map.is_some() as u64 * (1 + 1 + 4 + 1);
    let spare = cfg.wind.is_some() as u64 * 8;
    map + spare + cfg.battery.is_some() as u64 * 4 + cfg.hotspots.is_some() as u64 * 16
}

/// Bytes per patch a large world adds (src/scale.rs): phi_hz's own diffusion scratch, for
/// the two fields updated at once, and the next tick's phi_de and phi_hz computed during
/// the moves (fields/ahead.rs), with phi_hz's own buffer for the transport with wind; in
/// a crowded world whose turns are not planned (fleet/plan.rs), phi_de - kappa
/// phi_hz of this tick and the next.
pub fn large_world_bytes_per_patch(cfg: &Config) -> u64 {
    if crate::scale::is_large(cfg.num_patches()) {
        let utility = crate::scale::look_ahead_makes_utility(cfg) as u64 * 16;
        8 + 8 + 8 + cfg.wind.is_some() as u64 * 8 + utility
    } else {
        0
    }
}

/// Bytes per carrier a large world adds: its turn's plan and where it stands as the moves
/// begin (fleet/plan.rs).
pub fn large_world_bytes_per_carrier(cfg: &Config) -> u64 {
    let planned = crate::scale::is_large(cfg.num_patches()) && crate::fleet::turns_are_planned(cfg);
    planned as u64 * crate::fleet::BYTES_PER_PLANNED_CARRIER as u64
}

/// Estimated bytes of one world of `cfg` (a [`crate::Simulation`]).
pub fn world_bytes(cfg: &Config) -> u64 {
    cfg.num_patches() as u64 * (BYTES_PER_PATCH + scenario_bytes_per_patch(cfg) + large_world_bytes_per_patch(cfg))
        + cfg.num_carriers as u64 * (BYTES_PER_CARRIER + large_world_bytes_per_carrier(cfg))
        + cfg.max_active_des as u64 * BYTES_PER_DEMAND
        + 4096
}

/// Memory this process may use: what the OS reports as available, or 1 TiB when it
/// cannot be read (not Linux).
pub fn available_bytes() -> u64 {
    let read = || -> Option<u64> {
        let text = std::fs::read_to_string("/proc/meminfo").ok()?;
        let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    };
    read().unwrap_or(1 << 40)
}

/// Err(Memory) naming `what` when `bytes` exceed what is available.
pub fn check_fits(bytes: u128, what: &str) -> Result<()> {
    // Small requests always fit; skip reading /proc for them (worlds are created often).
    if bytes < 64 << 20 {
        return Ok(());
    }
    let available = available_bytes() as u128;
    if bytes > available {
        return Err(Error::Memory(format!(
            "{what} needs about {} of memory; this machine has {} available",
            human(bytes),
            human(available)
        )));
    }
    Ok(())
}

fn human(bytes: u128) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.0} kB", b / 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sizes the estimate takes from the structs, and the docs state: a carrier with
    /// its index entries in 48 bytes, a patch's slot in 8.
    #[test]
    fn entry_sizes_are_those_of_the_structs() {
        assert_eq!(size_of::<Carrier>(), 48);
        assert_eq!(size_of::<PatchSlot>(), 4 + 4);
        assert_eq!(BYTES_PER_CARRIER, 73);
        // A plan: a 3 x 3 block of u32, the box's bits, four f64; where a carrier stands.
        assert_eq!(crate::fleet::BYTES_PER_PLANNED_CARRIER, 72 + 24);
    }

    #[test]
    fn paper_world_is_small_and_huge_batches_are_refused() {
        let cfg = Config::default();
        let b = world_bytes(&cfg);
        assert!(b > 33 * 33 * 80 && b < 200_000, "{b}");
        assert!(check_fits(b as u128, "one world").is_ok());
        let e = check_fits(b as u128 * 1_000_000_000, "a VecEnv of 1e9 worlds").unwrap_err().to_string();
        assert!(e.contains("a VecEnv of 1e9 worlds") && e.contains("GB"), "{e}");
    }

    #[test]
    fn the_largest_world_of_the_scale_table_fits_easily() {
        // 2049 x 2049 with 400,000 carriers: about 0.55 GB, far below this machine's 24 GB.
        let t: toml::Table =
            "world_width = 2049\nworld_height = 2049\nnum_carriers = 400000\nmax_active_des = 116000".parse().unwrap();
        let b = world_bytes(&Config::from_table(t).unwrap());
        assert!((4.5e8..6.5e8).contains(&(b as f64)), "{b}");
    }
}
