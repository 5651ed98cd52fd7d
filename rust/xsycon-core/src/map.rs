//! Static walls (the `[map]` scenario table, docs/scenarios.md "obstacle_map" and
//! "bounded"): which patches are walls, read from a text grid or put on the world's
//! border, and what the other components need to respect them: the movement mask
//! (hazard-blocked or wall), the open patches hazards may take, and the per-patch wall
//! counts the field transport uses for its no-flux rule.
//!
//! A wall is unlike a blocked patch: it never moves, never holds a demand, a carrier or
//! any field, emits no phi_hz, and nothing diffuses or blows through it.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::torus::Torus;

/// The walls of a world and what is derived from them.
#[derive(Debug, Clone)]
pub struct Map {
    pub walls: Vec<bool>,
    /// Patches that are not walls, in index order.
    pub open: Vec<u32>,
    /// The wall patches, in index order.
    pub wall_cells: Vec<u32>,
    /// Charging stations marked `S` in the grid.
    pub stations: Vec<u32>,
    /// For each open patch next to a wall: (patch, walls among its 8 Moore neighbours,
    /// walls among its 4 von Neumann neighbours).
    pub wall_adjacent: Vec<(u32, u8, u8)>,
    /// blocked || wall, kept current by [`Map::refresh`].
    pub obstructed: Vec<bool>,
}

impl Map {
    /// The map of `cfg`, or None without a `[map]` table. Errors name the map and the
    /// row and column of a bad cell.
    pub fn of(cfg: &Config, torus: &Torus) -> Result<Option<Map>> {
        let Some(m) = &cfg.map else { return Ok(None) };
        let name = if m.file.is_empty() { "map.rows".to_string() } else { format!("map `{}`", m.file) };
        let (w, h) = (torus.width, torus.height);
        let mut walls = vec![false; w * h];
        let mut stations = Vec::new();
        if !m.rows.is_empty() {
            let cols = m.rows[0].chars().count();
            if m.rows.len() != h || cols != w {
                return Err(Error::config(format!(
                    "{name} is {cols} x {} cells but the world is world_width x world_height = {w} x {h}; set them to the map's size",
                    m.rows.len()
                )));
            }
            for (r, row) in m.rows.iter().enumerate() {
                if row.chars().count() != w {
                    return Err(Error::config(format!(
                        "{name} row {}: {} cells, expected {w} like the first row",
                        r + 1,
                        row.chars().count()
                    )));
                }
                // Row 0 of the text is the top of the world: the largest pycor.
                let pycor = torus.max_pycor() - r as i32;
                for (c, ch) in row.chars().enumerate() {
                    let p = torus.index(torus.min_pxcor + c as i32, pycor);
                    match ch {
                        '#' => walls[p] = true,
                        '.' => {}
                        'S' => stations.push(p as u32),
                        _ => {
                            return Err(Error::config(format!(
                                "{name} row {} column {}: `{ch}`: expected `#` (wall), `.` (free) or `S` (station)",
                                r + 1,
                                c + 1
                            )))
                        }
                    }
                }
            }
        }
        if m.bounded {
            for x in 0..w {
                walls[x] = true;
                walls[(h - 1) * w + x] = true;
            }
            for y in 0..h {
                walls[y * w] = true;
                walls[y * w + w - 1] = true;
            }
        }
        let open: Vec<u32> = (0..w * h).filter(|&p| !walls[p]).map(|p| p as u32).collect();
        if open.is_empty() {
            return Err(Error::config(format!("{name} has no free cell")));
        }
        let wall_adjacent = open
            .iter()
            .filter_map(|&p| {
                let moore = torus.block9[p as usize].iter().filter(|&&q| walls[q as usize]).count() as u8;
                let vn = torus.neighbours4[p as usize].iter().filter(|&&q| walls[q as usize]).count() as u8;
                (moore > 0).then_some((p, moore, vn))
            })
            .collect();
        let wall_cells = (0..w * h).filter(|&p| walls[p]).map(|p| p as u32).collect();
        Ok(Some(Map { obstructed: walls.clone(), walls, open, wall_cells, stations, wall_adjacent }))
    }

    /// Recompute the movement mask after the hazard layer changed.
    pub fn refresh(&mut self, blocked: &[bool]) {
        for ((o, &w), &b) in self.obstructed.iter_mut().zip(&self.walls).zip(blocked) {
            *o = w || b;
        }
    }

    /// Steps from each patch to the nearest of `targets` (4-neighbour moves) over patches
    /// that are not `obstructed`, u32::MAX where none is reachable: the battery's way home.
    pub fn distances_to(obstructed: Option<&[bool]>, torus: &Torus, targets: &[u32]) -> Vec<u32> {
        let n = torus.num_patches();
        let mut dist = vec![u32::MAX; n];
        let mut queue = std::collections::VecDeque::new();
        for &t in targets {
            dist[t as usize] = 0;
            queue.push_back(t as usize);
        }
        while let Some(p) = queue.pop_front() {
            for q in torus.neighbours4[p] {
                let q = q as usize;
                if dist[q] == u32::MAX && !obstructed.is_some_and(|w| w[q]) {
                    dist[q] = dist[p] + 1;
                    queue.push_back(q);
                }
            }
        }
        dist
    }
}

/// The patch of (x, y) in the world of `torus`, or an error naming `what` if it is outside.
pub fn patch_at(torus: &Torus, x: i32, y: i32, what: &str) -> Result<usize> {
    let inside =
        (torus.min_pxcor..=torus.max_pxcor()).contains(&x) && (torus.min_pycor..=torus.max_pycor()).contains(&y);
    if !inside {
        return Err(Error::config(format!(
            "{what} at ({x}, {y}) is outside the map (pxcor {}..{}, pycor {}..{})",
            torus.min_pxcor,
            torus.max_pxcor(),
            torus.min_pycor,
            torus.max_pycor()
        )));
    }
    Ok(torus.index(x, y))
}
