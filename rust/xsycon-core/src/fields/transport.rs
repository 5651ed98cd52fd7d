//! Transport beyond SPEC 4.5 (docs/scenarios.md "obstacle_map", "bounded", "wind"): the
//! no-flux rule at walls and the upwind advection term. Both are corrections applied to
//! the plain diffusion of the field, computed from the field as it was before that
//! diffusion (`prev`), so the tick's transport is one explicit step:
//!
//! new = prev + diffusion(prev) + advection(prev)
//!
//! * Walls hold no field. A patch keeps the diffusion shares it would give to wall
//!   neighbours (NetLogo's `diffuse` at a world edge), so no mass enters or leaves walls.
//! * Wind (u_x, u_y) in cells per tick moves a share |u_x| of each patch's content to its
//!   downwind x neighbour and |u_y| to its downwind y neighbour (first-order upwind,
//!   conservative); a share bound for a wall stays. Positivity (and so stability) holds
//!   when d + |u_x| + |u_y| <= 1, which config validation enforces.

use crate::config::Diffusion;
use crate::map::Map;
use crate::torus::Torus;

/// Apply the wall and wind corrections to `v`, the plain diffusion of `prev` with share `d`.
pub(super) fn fix_and_advect(
    v: &mut [f64],
    prev: &[f64],
    torus: &Torus,
    d: f64,
    kind: Diffusion,
    map: Option<&Map>,
    wind: Option<(f64, f64)>,
) {
    if let Some(m) = map {
        keep_wall_shares(v, prev, d, kind, m);
    }
    if let Some((ux, uy)) = wind {
        let (ax, ay) = (ux.abs(), uy.abs());
        // neighbours4 is N, E, S, W.
        let (down_x, up_x) = if ux >= 0.0 { (1, 3) } else { (3, 1) };
        let (down_y, up_y) = if uy >= 0.0 { (0, 2) } else { (2, 0) };
        let walls = map.map(|m| m.walls.as_slice());
        let open = |q: u32| !walls.is_some_and(|w| w[q as usize]);
        for (p, nb) in torus.neighbours4.iter().enumerate() {
            if !open(p as u32) {
                continue;
            }
            let mut out = 0.0;
            if open(nb[down_x]) {
                out += ax;
            }
            if open(nb[down_y]) {
                out += ay;
            }
            // A wall upwind holds 0, so it sends nothing.
            v[p] += ax * prev[nb[up_x] as usize] + ay * prev[nb[up_y] as usize] - out * prev[p];
        }
    }
    if let Some(m) = map {
        zero_walls(v, m);
    }
}

/// The shares a wall-adjacent patch would have given to its wall neighbours stay (from
/// `prev`, the field before the diffusion).
fn keep_wall_shares(v: &mut [f64], prev: &[f64], d: f64, kind: Diffusion, m: &Map) {
    for &(p, moore, vn) in &m.wall_adjacent {
        v[p as usize] += kept_share(d, kind, moore, vn) * prev[p as usize];
    }
}

/// Walls hold no field.
fn zero_walls(v: &mut [f64], m: &Map) {
    for &p in &m.wall_cells {
        v[p as usize] = 0.0;
    }
}

/// The wall rule at one patch of class `class` ([`Map::wall_class`]), from its plain
/// diffusion `new` and its value `before` the diffusion: the same values as
/// [`keep_wall_shares`] then [`zero_walls`], written as selects so that the diffusion's
/// last pass stays vectorised ([`super::diffuse_walled`]).
#[inline(always)]
pub(super) fn walled(new: f64, before: f64, class: u8, d: f64, kind: Diffusion) -> f64 {
    let (moore, vn) = (class & 0xf, class >> 4);
    let kept = new + kept_share(d, kind, moore, vn) * before;
    if class == Map::WALL_CLASS {
        0.0
    } else if class == 0 {
        new
    } else {
        kept
    }
}

/// The share of its value a patch with `moore` walls among its 8 neighbours and `vn` among
/// its 4 keeps instead of giving it to them (d walls / k for the stencil's k): the one
/// expression of the rule, for the whole field and for one patch ([`walled`], also the
/// look-ahead's patch-up around sources, fields/ahead.rs).
#[inline(always)]
fn kept_share(d: f64, kind: Diffusion, moore: u8, vn: u8) -> f64 {
    match kind {
        Diffusion::Moore8 => d * moore as f64 / 8.0,
        Diffusion::Vonneumann4 => d * vn as f64 / 4.0,
    }
}
