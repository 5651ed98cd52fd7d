//! Field update kernels (SPEC 4): decay, leak, reseed and conservative diffusion on
//! the torus. Written as row passes over contiguous slices so they vectorise.

use crate::config::Diffusion;

/// Scratch buffers reused across ticks so the field update allocates nothing.
#[derive(Debug, Clone)]
pub struct DiffusionScratch {
    rows: Vec<f64>,
}

impl DiffusionScratch {
    pub fn new(n: usize) -> Self {
        DiffusionScratch { rows: vec![0.0; n] }
    }
}

/// Diffuse `v` (row-major, `width` columns) in place with share `d`, and return the
/// sum and the sum of squares of the result (for the per-tick statistics).
///
/// moore8: each patch keeps (1 - d) v and gives d v / 8 to each of its 8 neighbours,
/// i.e. new = (1 - d) v + d/8 (box3x3(v) - v); the 3x3 box sum is separable, so it is
/// done as a horizontal then a vertical 3-sum. vonneumann4: new = (1 - d) v + d/4 (N+E+S+W).
pub fn diffuse(v: &mut [f64], width: usize, d: f64, kind: Diffusion, scratch: &mut DiffusionScratch) -> (f64, f64) {
    let height = v.len() / width;
    let rows = &mut scratch.rows;
    match kind {
        Diffusion::Moore8 => {
            // rows[i] = v[x-1] + v[x] + v[x+1] (wrapping in x)
            row_sums(v, rows, width, true);
            let keep = 1.0 - d - d / 8.0;
            let share = d / 8.0;
            combine_columns(v, rows, width, height, |c, up, mid, down| keep * c + share * (up + mid + down))
        }
        Diffusion::Vonneumann4 => {
            // rows[i] = v[x-1] + v[x+1]; the vertical pass adds v[y-1] + v[y+1].
            row_sums(v, rows, width, false);
            let keep = 1.0 - d;
            let share = d / 4.0;
            combine_vn(v, rows, width, height, keep, share)
        }
    }
}

fn row_sums(v: &[f64], out: &mut [f64], width: usize, include_centre: bool) {
    let c = if include_centre { 1.0 } else { 0.0 };
    for (src, dst) in v.chunks_exact(width).zip(out.chunks_exact_mut(width)) {
        dst[0] = src[width - 1] + c * src[0] + src[1];
        for x in 1..width - 1 {
            dst[x] = src[x - 1] + c * src[x] + src[x + 1];
        }
        dst[width - 1] = src[width - 2] + c * src[width - 1] + src[0];
    }
}

/// new[y] = f(v[y], rows[y-1], rows[y], rows[y+1]), wrapping in y, written into `v`.
/// Only `v[y]` itself is read from `v`, so writing it in place is safe.
fn combine_columns(
    v: &mut [f64],
    rows: &[f64],
    width: usize,
    height: usize,
    f: impl Fn(f64, f64, f64, f64) -> f64,
) -> (f64, f64) {
    let (mut sum, mut sumsq) = (0.0, 0.0);
    for y in 0..height {
        let up = &rows[((y + height - 1) % height) * width..][..width];
        let mid = &rows[y * width..][..width];
        let down = &rows[((y + 1) % height) * width..][..width];
        let cur = &mut v[y * width..][..width];
        for x in 0..width {
            let n = f(cur[x], up[x], mid[x], down[x]);
            cur[x] = n;
            sum += n;
            sumsq += n * n;
        }
    }
    (sum, sumsq)
}

fn combine_vn(v: &mut [f64], pairs: &mut [f64], width: usize, height: usize, keep: f64, share: f64) -> (f64, f64) {
    // The vertical neighbours are old values of v, which this pass overwrites; so first
    // fold them into `pairs` (pairs[y] += v[y-1] + v[y+1]) and only then write v.
    for y in 0..height {
        let (up, down) = (((y + height - 1) % height) * width, ((y + 1) % height) * width);
        for x in 0..width {
            pairs[y * width + x] += v[up + x] + v[down + x];
        }
    }
    let (mut sum, mut sumsq) = (0.0, 0.0);
    for (c, p) in v.iter_mut().zip(pairs.iter()) {
        let n = keep * *c + share * *p;
        *c = n;
        sum += n;
        sumsq += n * n;
    }
    (sum, sumsq)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::torus::Torus;

    /// Direct transcription of NetLogo's rule: every patch gives d v / k to each neighbour.
    fn reference(v: &[f64], t: &Torus, d: f64, kind: Diffusion) -> Vec<f64> {
        let mut out: Vec<f64> = v.iter().map(|x| (1.0 - d) * x).collect();
        let offsets: Vec<(i32, i32)> = match kind {
            Diffusion::Moore8 => {
                (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))).filter(|&o| o != (0, 0)).collect()
            }
            Diffusion::Vonneumann4 => vec![(0, 1), (1, 0), (0, -1), (-1, 0)],
        };
        let k = offsets.len() as f64;
        for i in 0..v.len() {
            let (px, py) = t.coords(i);
            for &(dx, dy) in &offsets {
                out[t.index(px + dx, py + dy)] += d * v[i] / k;
            }
        }
        out
    }

    fn pseudo_random_field(n: usize) -> Vec<f64> {
        (0..n).map(|i| ((i * 7919 + 13) % 101) as f64 / 7.0).collect()
    }

    #[test]
    fn matches_give_away_rule_and_conserves_mass() {
        for &(w, h) in &[(33usize, 33usize), (5, 3), (4, 6)] {
            let t = Torus::new(w, h);
            for kind in [Diffusion::Moore8, Diffusion::Vonneumann4] {
                let v0 = pseudo_random_field(w * h);
                let expect = reference(&v0, &t, 0.2, kind);
                let mut v = v0.clone();
                let mut s = DiffusionScratch::new(w * h);
                let (sum, sumsq) = diffuse(&mut v, w, 0.2, kind, &mut s);
                for (a, b) in v.iter().zip(&expect) {
                    assert!((a - b).abs() < 1e-12, "{kind:?} {w}x{h}: {a} vs {b}");
                }
                let mass0: f64 = v0.iter().sum();
                assert!((sum - mass0).abs() < 1e-9 * mass0, "{kind:?}: mass {sum} vs {mass0}");
                let sq: f64 = v.iter().map(|x| x * x).sum();
                assert!((sumsq - sq).abs() < 1e-9 * sq);
            }
        }
    }

    #[test]
    fn point_source_spreads_by_the_stencil() {
        let t = Torus::new(9, 9);
        let mut v = vec![0.0; 81];
        v[t.index(0, 0)] = 8.0;
        let mut s = DiffusionScratch::new(81);
        diffuse(&mut v, 9, 0.5, Diffusion::Moore8, &mut s);
        assert!((v[t.index(0, 0)] - 4.0).abs() < 1e-12);
        assert!((v[t.index(1, 1)] - 0.5).abs() < 1e-12);
        assert!((v[t.index(-1, 0)] - 0.5).abs() < 1e-12);
        let mut v = vec![0.0; 81];
        v[t.index(0, 0)] = 8.0;
        diffuse(&mut v, 9, 0.5, Diffusion::Vonneumann4, &mut s);
        assert!((v[t.index(0, 1)] - 1.0).abs() < 1e-12);
        assert_eq!(v[t.index(1, 1)], 0.0);
    }
}
