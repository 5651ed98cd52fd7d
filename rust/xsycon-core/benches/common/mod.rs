//! The settings of the scale measurements, shared by `benches/scale.rs` and
//! `examples/large_world_run.rs` (which includes this file by path).
use xsycon_core::Config;

/// A `side` x `side` world with `carriers` carriers: the baseline's hazard 0.15 and kappa
/// 1.2, p_new_de and max_active_des scaled with the area (p_new_de capped at 1, SPEC's one
/// arrival per tick), no quota and no tick limit.
pub fn scale_config(side: u32, carriers: u32) -> Config {
    let area = (side * side) as f64 / (33.0 * 33.0);
    Config {
        world_width: side,
        world_height: side,
        num_carriers: carriers,
        hazard: 0.15,
        kappa: 1.2,
        p_new_de: (0.03 * area).min(1.0),
        max_active_des: (30.0 * area).round() as u32,
        de_quota: 0,
        max_ticks: u32::MAX,
        ..Default::default()
    }
}
