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
//!
//! The kernels here apply the rules in the diffusion's last pass, where each patch's value
//! before and after the diffusion is at hand (`diffuse_walled_body` for walls alone,
//! `transport_wind_into_body` with wind); `fix_and_advect` applies them after the
//! diffusion, patch by patch, as written above: the tests' reference.

use super::{moore8_combine, neighbour_sums, vonneumann4_combine, DiffusionScratch, NeighbourSums};
use crate::config::Diffusion;
use crate::map::Map;
use crate::torus::Torus;

/// The wind of one tick as the upwind scheme uses it: the shares |u_x| and |u_y| and the
/// side each comes from. Neighbours are N (+y, the next row), E (+x), S, W, as in
/// [`Torus::neighbours4`]; a wind blowing east (u_x >= 0) brings the west neighbour's
/// share and sends to the east one.
#[derive(Debug, Clone, Copy)]
pub(super) struct Upwind {
    pub ax: f64,
    pub ay: f64,
    /// u_x >= 0: the x share comes from the west (column - 1) and goes east.
    pub from_west: bool,
    /// u_y >= 0: the y share comes from the south (row - 1) and goes north.
    pub from_south: bool,
}

impl Upwind {
    pub(super) fn of((ux, uy): (f64, f64)) -> Upwind {
        Upwind { ax: ux.abs(), ay: uy.abs(), from_west: ux >= 0.0, from_south: uy >= 0.0 }
    }

    /// The rows (of `h`, wrapped) upwind and downwind of row `y`.
    #[inline(always)]
    pub(super) fn rows_of(&self, y: usize, h: usize) -> (usize, usize) {
        upwind_downwind(y, h, self.from_south)
    }

    /// The columns (of `w`, wrapped) upwind and downwind of column `x`.
    #[inline(always)]
    pub(super) fn columns_of(&self, x: usize, w: usize) -> (usize, usize) {
        upwind_downwind(x, w, self.from_west)
    }

    /// Patch `p`'s upwind and downwind neighbours in x and in y, from its von Neumann
    /// neighbours `nb` (N, E, S, W): ((up_x, down_x), (up_y, down_y)).
    #[inline(always)]
    fn neighbours_of(&self, nb: &[u32; 4]) -> ((usize, usize), (usize, usize)) {
        let [n, e, s, w] = nb.map(|q| q as usize);
        let x = if self.from_west { (w, e) } else { (e, w) };
        let y = if self.from_south { (s, n) } else { (n, s) };
        (x, y)
    }

    /// The wall rule and the advection at one patch of class `class` ([`Map::wall_class`]):
    /// `diffused` is its plain diffusion, `before` its value before it, `up` the values of
    /// its upwind x and y neighbours before it and `down` the classes of its downwind x and
    /// y neighbours. The one expression of the rule, for the whole field
    /// ([`super::transport_wind_into`]) and for one patch ([`Upwind::at`]); the same values
    /// as `fix_and_advect` (a wall holds 0 before, so it sends nothing).
    #[inline(always)]
    pub(super) fn advected(
        &self,
        diffused: f64,
        before: f64,
        class: u8,
        up: (f64, f64),
        down: (u8, u8),
        (d, kind): (f64, Diffusion),
    ) -> f64 {
        let kept = walled(diffused, before, class, d, kind);
        let open = |c: u8| c != Map::WALL_CLASS;
        let out = (if open(down.0) { self.ax } else { 0.0 }) + (if open(down.1) { self.ay } else { 0.0 });
        let v = kept + (self.ax * up.0 + self.ay * up.1 - out * before);
        if class == Map::WALL_CLASS {
            0.0
        } else {
            v
        }
    }

    /// [`Upwind::advected`] at patch `p` of the field `v` before the transport, whose plain
    /// diffusion at `p` is `diffused`; `wall_class` is the map's, if there is one.
    pub(super) fn at(
        &self,
        diffused: f64,
        v: &[f64],
        p: usize,
        torus: &Torus,
        wall_class: Option<&[u8]>,
        stencil: (f64, Diffusion),
    ) -> f64 {
        let ((up_x, down_x), (up_y, down_y)) = self.neighbours_of(&torus.neighbours4[p]);
        let class = |q: usize| wall_class.map_or(0, |c| c[q]);
        self.advected(diffused, v[p], class(p), (v[up_x], v[up_y]), (class(down_x), class(down_y)), stencil)
    }
}

/// The indices upwind and downwind of `i` among `n` (wrapped) on an axis whose wind comes
/// from below (`from_low`: from index i - 1) or above. Without a division: the kernel asks
/// at both ends of every row.
#[inline(always)]
fn upwind_downwind(i: usize, n: usize, from_low: bool) -> (usize, usize) {
    let (low, high) = (if i == 0 { n - 1 } else { i - 1 }, if i + 1 == n { 0 } else { i + 1 });
    if from_low {
        (low, high)
    } else {
        (high, low)
    }
}

/// `diffuse_body` (fields.rs) with the wall rule folded into its last pass:
/// each patch's new value and its value before are at hand there, so the rule takes no
/// pass of its own over the field ([`walled`], the same values as applying it
/// after the diffusion). `wall_class` is [`Map::wall_class`].
#[inline(always)]
pub(super) fn diffuse_walled_body(
    v: &mut [f64],
    width: usize,
    d: f64,
    kind: Diffusion,
    scratch: &mut DiffusionScratch,
    wall_class: &[u8],
) {
    assert_eq!(wall_class.len(), v.len(), "a wall class for every patch");
    match neighbour_sums(v, width, d, kind, &mut scratch.rows) {
        ((keep, share), NeighbourSums::Moore8(r)) => {
            for ((((c, u), m), dn), &k) in v.iter_mut().zip(r.up).zip(r.mid).zip(r.down).zip(wall_class) {
                let new = moore8_combine(keep, share, *c, *u, *m, *dn);
                *c = walled(new, *c, k, d, kind);
            }
        }
        ((keep, share), NeighbourSums::Vonneumann4(sums)) => {
            for ((c, p), &k) in v.iter_mut().zip(sums).zip(wall_class) {
                let new = vonneumann4_combine(keep, share, *c, *p);
                *c = walled(new, *c, k, d, kind);
            }
        }
    }
}

/// [`super::transport_wind_into`]: the diffusion of `src` into `dst` row by row, then on each row
/// the wall rule and the advection from `src` ([`Upwind::advected`]), which
/// reads the rows above and below and the columns either side: the same values as the
/// diffusion followed by `fix_and_advect`, without copying the field first or
/// a pass of its own. A world without walls reads a row of zero classes instead.
#[inline(always)]
pub(super) fn transport_wind_into_body(
    src: &[f64],
    dst: &mut [f64],
    width: usize,
    (d, kind): (f64, Diffusion),
    scratch: &mut DiffusionScratch,
    wall_class: Option<&[u8]>,
    wind: (f64, f64),
) {
    let (w, n) = (width, src.len());
    assert_eq!(dst.len(), n, "a destination of the field's size");
    assert!(wall_class.is_none_or(|c| c.len() == n), "a wall class for every patch");
    let h = n / w;
    let u = Upwind::of(wind);
    let DiffusionScratch { rows, open_row } = scratch;
    open_row.resize(w, 0);
    let ((keep, share), sums) = neighbour_sums(src, w, d, kind, rows);
    let classes = |y: usize| wall_class.map_or(&open_row[..], |c| &c[y * w..(y + 1) * w]);
    for y in 0..h {
        let r = y * w;
        let (s, out) = (&src[r..r + w], &mut dst[r..r + w]);
        let row = r..r + w;
        match &sums {
            NeighbourSums::Moore8(rs) => {
                let (up, mid, down) = (&rs.up[row.clone()], &rs.mid[row.clone()], &rs.down[row]);
                for ((((o, &c), &u), &m), &dn) in out.iter_mut().zip(s).zip(up).zip(mid).zip(down) {
                    *o = moore8_combine(keep, share, c, u, m, dn);
                }
            }
            NeighbourSums::Vonneumann4(p) => {
                for ((o, &c), &sum) in out.iter_mut().zip(s).zip(&p[row]) {
                    *o = vonneumann4_combine(keep, share, c, sum);
                }
            }
        }
        let (y_up, y_down) = u.rows_of(y, h);
        let s_up = &src[y_up * w..(y_up + 1) * w];
        let (k, k_down) = (classes(y), classes(y_down));
        // Columns 0 and w - 1 wrap; the rest read their x neighbours one to either side.
        let one = |x: usize, diffused: f64| {
            let (x_up, x_down) = u.columns_of(x, w);
            u.advected(diffused, s[x], k[x], (s[x_up], s_up[x]), (k[x_down], k_down[x]), (d, kind))
        };
        let (first, last) = (one(0, out[0]), one(w - 1, out[w - 1]));
        if w > 2 {
            let (s_west, s_east) = (&s[..w - 2], &s[2..]);
            let (k_west, k_east) = (&k[..w - 2], &k[2..]);
            let (s_up_x, k_down_x) = if u.from_west { (s_west, k_east) } else { (s_east, k_west) };
            let inner = out[1..w - 1]
                .iter_mut()
                .zip(&s[1..w - 1])
                .zip(&k[1..w - 1])
                .zip(s_up_x)
                .zip(&s_up[1..w - 1])
                .zip(k_down_x)
                .zip(&k_down[1..w - 1]);
            for ((((((o, &c), &kc), &ux), &uy), &kdx), &kdy) in inner {
                *o = u.advected(*o, c, kc, (ux, uy), (kdx, kdy), (d, kind));
            }
        }
        out[0] = first;
        out[w - 1] = last;
    }
}

/// Apply the wall and wind corrections to `v`, the plain diffusion of `prev` with share `d`:
/// the rules as written, patch by patch after the diffusion, which the kernels that fold
/// them into the diffusion's last pass are tested against (fields/tests.rs).
#[cfg(test)]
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
        keep_wall_shares(v, prev, torus, d, kind, m);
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
#[cfg(test)]
fn keep_wall_shares(v: &mut [f64], prev: &[f64], torus: &Torus, d: f64, kind: Diffusion, m: &Map) {
    let walls = |ps: &[u32]| ps.iter().filter(|&&q| m.walls[q as usize]).count() as u8;
    for p in (0..v.len()).filter(|&p| !m.walls[p]) {
        let (moore, vn) = (walls(&torus.block9[p]), walls(&torus.neighbours4[p]));
        if moore > 0 {
            v[p] += kept_share(d, kind, moore, vn) * prev[p];
        }
    }
}

/// Walls hold no field.
#[cfg(test)]
fn zero_walls(v: &mut [f64], m: &Map) {
    for (x, _) in v.iter_mut().zip(&m.walls).filter(|(_, &wall)| wall) {
        *x = 0.0;
    }
}

/// The wall rule at one patch of class `class` ([`Map::wall_class`]), from its plain
/// diffusion `new` and its value `before` the diffusion: the same values as
/// `keep_wall_shares` then `zero_walls`, written as selects so that the diffusion's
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
