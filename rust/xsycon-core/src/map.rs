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
    /// Charging stations marked `S` in the grid.
    pub stations: Vec<u32>,
    /// blocked || wall, kept current by [`Map::refresh`].
    pub obstructed: Vec<bool>,
    /// Per patch, what the field transport's wall rule needs (fields/transport.rs): for an
    /// open patch its walls among its 8 Moore neighbours (bits 0-3) and its 4 von Neumann
    /// neighbours (bits 4-7), 0 away from walls; [`Map::WALL_CLASS`] on a wall.
    pub wall_class: Vec<u8>,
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
            let (grid_w, grid_h) = (m.rows[0].chars().count(), m.rows.len());
            if !m.repeat && (grid_h != h || grid_w != w) {
                return Err(Error::config(format!(
                    "{name} is {grid_w} x {grid_h} cells but the world is world_width x world_height = {w} x {h}; \
                     set them to the map's size, or set map.repeat = true to repeat the map over the world"
                )));
            }
            let mut grid = Vec::with_capacity(grid_h);
            for (r, row) in m.rows.iter().enumerate() {
                let cells: Vec<char> = row.chars().collect();
                if cells.len() != grid_w {
                    return Err(Error::config(format!(
                        "{name} row {}: {} cells, expected {grid_w} like the first row",
                        r + 1,
                        cells.len()
                    )));
                }
                if let Some((c, ch)) = cells.iter().enumerate().find(|(_, ch)| !matches!(ch, '#' | '.' | 'S')) {
                    return Err(Error::config(format!(
                        "{name} row {} column {}: `{ch}`: expected `#` (wall), `.` (free) or `S` (station)",
                        r + 1,
                        c + 1
                    )));
                }
                grid.push(cells);
            }
            // World row r (from the north edge) and column c take the grid's cell
            // (r mod rows, c mod columns): without `repeat` the sizes are equal.
            for r in 0..h {
                // Row 0 of the text is the top of the world: the largest pycor.
                let pycor = torus.max_pycor() - r as i32;
                for c in 0..w {
                    let p = torus.index(torus.min_pxcor + c as i32, pycor);
                    match grid[r % grid_h][c % grid_w] {
                        '#' => walls[p] = true,
                        'S' => stations.push(p as u32),
                        _ => {}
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
        let wall_class = (0..w * h)
            .map(|p| {
                if walls[p] {
                    return Self::WALL_CLASS;
                }
                let count = |ps: &[u32]| ps.iter().filter(|&&q| walls[q as usize]).count() as u8;
                count(&torus.block9[p]) | count(&torus.neighbours4[p]) << 4
            })
            .collect();
        Ok(Some(Map { obstructed: walls.clone(), walls, open, stations, wall_class }))
    }

    /// [`Map::wall_class`] of a wall: no open patch's (at most 8 and 4 wall neighbours).
    pub const WALL_CLASS: u8 = 0xff;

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

#[cfg(test)]
mod tests {
    use super::*;

    /// The map of a config of `toml` on a small world's scalars (few demands, short radii).
    fn map_of(toml: &str) -> Result<Map> {
        let small = "num_carriers = 1\nhazard = 0.0\nservice_radius = 1.0\nseparation_radius = 0.5\nmax_active_des = 2\ninitial_des = 0\n";
        let cfg = Config::from_table(format!("{small}{toml}").parse().unwrap())?;
        let torus = Torus::new(cfg.world_width as usize, cfg.world_height as usize);
        Ok(Map::of(&cfg, &torus)?.expect("a [map] table"))
    }

    /// The cell of the grid `rows` (top row north) at world column c, row r from the north.
    fn cell(torus: &Torus, c: usize, r: usize) -> usize {
        torus.index(torus.min_pxcor + c as i32, torus.max_pycor() - r as i32)
    }

    /// A repeated grid puts its cell (r mod rows, c mod columns) at every world cell,
    /// cut at the east and south edges, stations included, in the text's order.
    #[test]
    fn a_repeated_grid_tiles_the_world_from_its_north_west_corner() {
        let grid = ["#.S", "..#"];
        let m = map_of("world_width = 8\nworld_height = 5\n[map]\nrepeat = true\nrows = [\"#.S\", \"..#\"]").unwrap();
        let torus = Torus::new(8, 5);
        let mut stations = Vec::new();
        for r in 0..5 {
            for c in 0..8 {
                let ch = grid[r % 2].as_bytes()[c % 3];
                assert_eq!(m.walls[cell(&torus, c, r)], ch == b'#', "column {c} row {r}");
                if ch == b'S' {
                    stations.push(cell(&torus, c, r) as u32);
                }
            }
        }
        assert_eq!(m.stations, stations);
        assert_eq!(m.stations.len(), 3 * 2, "columns 2 and 5 (not 8: cut) of rows 0, 2 and 4");
    }

    /// Repeating a grid of the world's own size changes nothing; without `repeat` a grid
    /// of another size is refused, naming the option.
    #[test]
    fn repeat_is_the_plain_map_at_the_maps_size_and_named_when_sizes_differ() {
        let rows = "rows = [\"#..\", \".S.\", \"..#\"]";
        let base = "world_width = 3\nworld_height = 3\n";
        let plain = map_of(&format!("{base}[map]\n{rows}")).unwrap();
        let repeated = map_of(&format!("{base}[map]\nrepeat = true\n{rows}")).unwrap();
        assert_eq!((plain.walls, plain.stations, plain.open), (repeated.walls, repeated.stations, repeated.open));
        let e = map_of(&format!("world_width = 6\nworld_height = 3\n[map]\n{rows}")).unwrap_err();
        let e = e.to_string();
        assert!(e.contains("is 3 x 3 cells but the world is") && e.contains("map.repeat = true"), "{e}");
        // A bad cell is still named by its row and column in the grid.
        let e = map_of("world_width = 9\nworld_height = 9\n[map]\nrepeat = true\nrows = [\"..\", \".x\"]").unwrap_err();
        assert!(e.to_string().contains("row 2 column 2: `x`"), "{e}");
    }
}
