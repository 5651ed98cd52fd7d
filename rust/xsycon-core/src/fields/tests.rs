//! The field kernels against straightforward versions of SPEC 4, and their SIMD tiers
//! against the plain loops.

use super::*;

/// The fused diffusion and sums against diffusion, then sum_and_sumsq, bit for bit
/// (widths whose field is and is not a multiple of the 8 running sums).
#[test]
fn diffusion_with_sums_is_diffusion_then_sums() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    for (w, h) in [(33, 33), (3, 3), (8, 5), (17, 4), (129, 7)] {
        let v: Vec<f64> = (0..w * h).map(|_| rng.random::<f64>() * 3.0).collect();
        let (mut a, mut b) = (v.clone(), v);
        let (mut sa, mut sb) = (DiffusionScratch::default(), DiffusionScratch::default());
        for _ in 0..3 {
            diffuse(&mut a, w, 0.37, Diffusion::Moore8, &mut sa);
            let (sum, sumsq) = diffuse_moore8_with_sums(&mut b, w, 0.37, &mut sb);
            let (want_sum, want_sumsq) = sum_and_sumsq(&a);
            assert_eq!(
                a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                b.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "{w} x {h}"
            );
            assert_eq!((sum.to_bits(), sumsq.to_bits()), (want_sum.to_bits(), want_sumsq.to_bits()), "{w} x {h}");
        }
    }
}

/// Direct transcription of NetLogo's rule: every patch gives d v / k to each neighbour.
fn reference(v: &[f64], t: &Torus, d: f64, kind: Diffusion) -> Vec<f64> {
    let mut out: Vec<f64> = v.iter().map(|x| (1.0 - d) * x).collect();
    let offsets: Vec<(i32, i32)> = match kind {
        Diffusion::Moore8 => (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a, b))).filter(|&o| o != (0, 0)).collect(),
        Diffusion::Vonneumann4 => vec![(0, 1), (1, 0), (0, -1), (-1, 0)],
    };
    let k = offsets.len() as f64;
    for (i, &vi) in v.iter().enumerate() {
        let (px, py) = t.coords(i);
        for &(dx, dy) in &offsets {
            out[t.index(px + dx, py + dy)] += d * vi / k;
        }
    }
    out
}

fn pseudo_random_field(n: usize) -> Vec<f64> {
    (0..n).map(|i| ((i * 7919 + 13) % 101) as f64 / 7.0).collect()
}

#[test]
fn diffusion_matches_give_away_rule_and_conserves_mass() {
    for &(w, h) in &[(33usize, 33usize), (5, 3), (4, 6)] {
        let t = Torus::new(w, h);
        for kind in [Diffusion::Moore8, Diffusion::Vonneumann4] {
            let v0 = pseudo_random_field(w * h);
            let expect = reference(&v0, &t, 0.2, kind);
            let mut v = v0.clone();
            let mut s = DiffusionScratch::default();
            diffuse(&mut v, w, 0.2, kind, &mut s);
            let (sum, sumsq) = sum_and_sumsq(&v);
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
    let mut s = DiffusionScratch::default();
    let mut v = vec![0.0; 81];
    v[t.index(0, 0)] = 8.0;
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

/// Every kernel tier this CPU has (AVX-512, AVX2) against the plain loops, bit for bit.
#[test]
fn simd_paths_are_bit_identical() {
    type Tier = (&'static str, fn(&mut [f64], &mut [f64], &[bool], Diffusion, &mut DiffusionScratch) -> (f64, f64));
    // One tick-like sequence of every kernel of a tier, on phi_de-like `a` and
    // phi_hz-like `b`; returns sums that depend on every kernel's output.
    macro_rules! tier {
        ($name:expr, $dd:ident, $dh:ident, $ddi:ident, $dhi:ident, $diff:ident, $diffs:ident) => {
            ($name, |a, b, blocked, kind, s| {
                #[allow(unused_unsafe)]
                // SAFETY: a tier is only listed where the CPU has its features.
                unsafe {
                    $dd(a, 0.98, 0.01);
                    $dh(b, 0.99, blocked, 12.0);
                    $diff(b, 33, 0.05, kind, s);
                    let sums = if kind == Diffusion::Moore8 {
                        $diffs(a, 33, 0.2, s)
                    } else {
                        $diff(a, 33, 0.2, kind, s);
                        sum_and_sumsq(a)
                    };
                    let mut c = a.to_vec();
                    $ddi(a, &mut c, 0.98, 0.01);
                    $dhi(&c.clone(), &mut c, 0.99, blocked, 12.0);
                    (sums.0 + sum_and_sumsq(&c).0, sums.1)
                }
            })
        };
    }
    #[allow(unused_mut)]
    let mut tiers: Vec<Tier> = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        if has_avx512() {
            tiers.push(tier!(
                "AVX-512",
                decay_demand_avx512,
                decay_hazard_avx512,
                decay_demand_into_avx512,
                decay_hazard_into_avx512,
                diffuse_avx512,
                diffuse_moore8_with_sums_avx512
            ));
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            tiers.push(tier!(
                "AVX2",
                decay_demand_avx2,
                decay_hazard_avx2,
                decay_demand_into_avx2,
                decay_hazard_into_avx2,
                diffuse_avx2,
                diffuse_moore8_with_sums_avx2
            ));
        }
    }
    let plain: Tier = tier!(
        "plain loops",
        decay_demand_body,
        decay_hazard_body,
        decay_demand_into_body,
        decay_hazard_into_body,
        diffuse_body,
        diffuse_moore8_with_sums_body
    );
    // Say which tiers were compared, so a host without them (where only the plain
    // loops run) is visible as such (CI prints it). The core's test build is optimised
    // (opt-level 3, Cargo.toml), so these are the kernels the release build runs.
    let profile = if cfg!(debug_assertions) { "test" } else { "release" };
    let names: Vec<&str> = tiers.iter().map(|t| t.0).collect();
    println!("fields: kernels {names:?} compared with the plain loops ({profile} build)");
    let t = Torus::new(33, 33);
    let blocked: Vec<bool> = (0..t.num_patches()).map(|i| i % 7 == 0).collect();
    for kind in [Diffusion::Moore8, Diffusion::Vonneumann4] {
        let run = |tier: &Tier| {
            let (mut a, mut b) = (pseudo_random_field(t.num_patches()), pseudo_random_field(t.num_patches()));
            let mut s = DiffusionScratch::default();
            let sums: Vec<(u64, u64)> = (0..50)
                .map(|_| {
                    let (x, y) = (tier.1)(&mut a, &mut b, &blocked, kind, &mut s);
                    (x.to_bits(), y.to_bits())
                })
                .collect();
            (a.iter().chain(&b).map(|x| x.to_bits()).collect::<Vec<u64>>(), sums)
        };
        let want = run(&plain);
        for tier in &tiers {
            assert!(run(tier) == want, "{} differs from the plain loops with {kind:?}", tier.0);
        }
    }
}

#[test]
fn decay_leak_floor_and_hazard_reseed() {
    let mut v = [1.0, 0.005, 0.0];
    decay_demand(&mut v, 0.98, 0.01);
    assert!((v[0] - 0.97).abs() < 1e-15);
    assert_eq!(&v[1..], &[0.0, 0.0], "the leak floors at zero");
    let mut v = [1.0, 2.0];
    decay_demand(&mut v, 0.5, 0.0);
    assert_eq!(v, [0.5, 1.0]);
    let mut h = [2.0, 2.0];
    decay_hazard(&mut h, 0.99, &[false, true], 12.0);
    assert!((h[0] - 1.98).abs() < 1e-15);
    assert_eq!(h[1], 12.0);
}

/// The utility kernel, in every tier the CPU has, is the turn's `de - kappa * hz` bit for
/// bit (no fused multiply-add, no reordering), on values of every magnitude and sign.
#[test]
fn utility_kernel_is_the_turns_arithmetic() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let n = 1089 + 7;
    let value = |rng: &mut rand_pcg::Pcg64| (rng.random::<f64>() - 0.3) * 10f64.powi(rng.random_range(-12..4));
    let (de, hz): (Vec<f64>, Vec<f64>) = (0..n).map(|_| (value(&mut rng), value(&mut rng))).unzip();
    for kappa in [1.2, 0.5, 0.0, 1.0 / 3.0] {
        let want: Vec<u64> = de.iter().zip(&hz).map(|(&d, &h)| (d - kappa * h).to_bits()).collect();
        let mut u = vec![0.0; n];
        utility_into(&de, &hz, kappa, &mut u);
        assert_eq!(u.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want, "dispatched, kappa {kappa}");
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            unsafe { utility_into_avx2(&de, &hz, kappa, &mut u) };
            assert_eq!(u.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want, "AVX2, kappa {kappa}");
        }
    }
}

/// The banded sweep (fields/banded.rs), in every kernel tier this CPU has, gives the decay
/// then the moore8 diffusion of the plain loops bit for bit: fields of one band and of
/// several, with a last band short or full, both decays, with and without the leak.
#[test]
fn banded_decay_and_diffusion_are_the_two_passes() {
    type Banded = (
        &'static str,
        fn(&[f64], &mut [f64], &[bool], &Config, usize, &mut DiffusionScratch),
        fn(&[f64], &mut [f64], &Config, usize, &mut DiffusionScratch),
    );
    #[allow(unused_mut)]
    let mut tiers: Vec<Banded> = vec![("plain loops", decay_hazard_diffuse_into_body, decay_demand_diffuse_into_body)];
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY (each closure): a tier is only listed where the CPU has its features.
        if has_avx512() {
            tiers.push((
                "AVX-512",
                |s, d, b, c, w, x| unsafe { decay_hazard_diffuse_into_avx512(s, d, b, c, w, x) },
                |s, d, c, w, x| unsafe { decay_demand_diffuse_into_avx512(s, d, c, w, x) },
            ));
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            tiers.push((
                "AVX2",
                |s, d, b, c, w, x| unsafe { decay_hazard_diffuse_into_avx2(s, d, b, c, w, x) },
                |s, d, c, w, x| unsafe { decay_demand_diffuse_into_avx2(s, d, c, w, x) },
            ));
        }
    }
    for (w, h) in [(33, 33), (7, 3), (5, 17), (40, 16), (40, 32), (40, 47), (1025, 20)] {
        let n = w * h;
        let src = pseudo_random_field(n);
        let blocked: Vec<bool> = (0..n).map(|i| i % 11 == 3).collect();
        for leak in [0.0, 0.05] {
            let cfg = Config { leak_de: leak, ..Config::default() };
            let mut scratch = DiffusionScratch::default();
            let (mut hz, mut de) = (vec![0.0; n], vec![0.0; n]);
            decay_hazard_into_body(&src, &mut hz, 1.0 - cfg.decay_hz, &blocked, cfg.hz_source);
            diffuse_body(&mut hz, w, cfg.diff_hz, Diffusion::Moore8, &mut scratch);
            decay_demand_into_body(&src, &mut de, 1.0 - cfg.decay_de, cfg.leak_de);
            diffuse_body(&mut de, w, cfg.diff_de, Diffusion::Moore8, &mut scratch);
            for (name, banded_hz, banded_de) in &tiers {
                let (mut got_hz, mut got_de) = (vec![-1.0; n], vec![-1.0; n]);
                banded_hz(&src, &mut got_hz, &blocked, &cfg, w, &mut scratch);
                banded_de(&src, &mut got_de, &cfg, w, &mut scratch);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got_hz), bits(&hz), "phi_hz, {name}, {w} x {h}, leak {leak}");
                assert_eq!(bits(&got_de), bits(&de), "phi_de, {name}, {w} x {h}, leak {leak}");
            }
        }
    }
}

/// A `w` x `h` torus with random walls on some 30% of its patches (never the first).
fn random_walls(rng: &mut rand_pcg::Pcg64, w: usize, h: usize) -> (Torus, Map) {
    use rand::RngExt;
    let rows: Vec<String> = (0..h)
        .map(|r| (0..w).map(|c| if (r, c) != (0, 0) && rng.random::<f64>() < 0.3 { '#' } else { '.' }).collect())
        .collect();
    let quoted: Vec<String> = rows.iter().map(|r| format!("\"{r}\"")).collect();
    let toml = format!(
        "world_width = {w}\nworld_height = {h}\nnum_carriers = 1\nhazard = 0.0\ninitial_des = 0\nmax_active_des = 1\n\
         service_radius = 1.0\nseparation_radius = 0.5\n[map]\nrows = [{}]",
        quoted.join(", ")
    );
    let cfg = Config::from_table(toml.parse().unwrap()).unwrap_or_else(|e| panic!("{e}"));
    let torus = Torus::new(w, h);
    let map = Map::of(&cfg, &torus).unwrap().unwrap();
    (torus, map)
}

/// A tier of `diffuse_walled`.
type WalledKernel = fn(&mut [f64], usize, f64, Diffusion, &mut DiffusionScratch, &[u8]);

/// The wall rule folded into the diffusion's last pass (`diffuse_walled`, each SIMD tier)
/// against the diffusion and then the rule on its own (`transport::fix_and_advect`
/// without wind, as the wind's path applies it), bit for bit: random walls, both
/// stencils, widths that are and are not multiples of the vector width.
#[test]
fn walled_diffusion_is_diffusion_then_the_wall_rule() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
    for (w, h) in [(33usize, 33usize), (8, 5), (129, 7), (3, 3), (17, 12)] {
        let (torus, map) = random_walls(&mut rng, w, h);
        for kind in [Diffusion::Moore8, Diffusion::Vonneumann4] {
            // A field as a tick leaves it: 0 on the walls.
            let v: Vec<f64> = (0..w * h).map(|p| if map.walls[p] { 0.0 } else { rng.random::<f64>() * 5.0 }).collect();
            let mut want = v.clone();
            diffuse(&mut want, w, 0.3, kind, &mut DiffusionScratch::default());
            transport::fix_and_advect(&mut want, &v, &torus, 0.3, kind, Some(&map), None);
            let bits = |x: &[f64]| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
            #[allow(unused_mut)]
            let mut tiers: Vec<(&str, WalledKernel)> =
                vec![("dispatched", diffuse_walled), ("plain", diffuse_walled_body)];
            #[cfg(target_arch = "x86_64")]
            {
                if has_avx512() {
                    // SAFETY: the CPU has AVX-512, checked just above.
                    tiers.push(("AVX-512", |v, w, d, k, s, c| unsafe { diffuse_walled_avx512(v, w, d, k, s, c) }));
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, checked just above.
                    tiers.push(("AVX2", |v, w, d, k, s, c| unsafe { diffuse_walled_avx2(v, w, d, k, s, c) }));
                }
            }
            for (name, f) in tiers {
                let mut got = v.clone();
                f(&mut got, w, 0.3, kind, &mut DiffusionScratch::default(), &map.wall_class);
                assert_eq!(bits(&got), bits(&want), "{name}, {w} x {h}, {kind:?}");
            }
        }
    }
}

/// A tier of `transport_wind_into`.
type WindKernel = fn(&[f64], &mut [f64], usize, (f64, Diffusion), &mut DiffusionScratch, Option<&[u8]>, (f64, f64));

/// The transport with wind in one pass (`transport_wind_into`, each SIMD tier) against the
/// diffusion and then the rules patch by patch (`transport::fix_and_advect`), bit for bit:
/// with and without random walls, both stencils, winds from every quarter and along the
/// axes, worlds three patches wide or high (the least a config allows) and widths that are
/// and are not multiples of the vector width.
#[test]
fn wind_transport_is_diffusion_then_the_rules() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(23);
    let winds = [(0.12, 0.07), (-0.2, 0.05), (0.03, -0.3), (-0.1, -0.1), (0.25, 0.0), (0.0, -0.25), (-0.0, 0.0)];
    for (w, h) in [(33usize, 33usize), (8, 5), (129, 7), (3, 3), (17, 12), (3, 9), (7, 3), (4, 6)] {
        let (torus, map) = random_walls(&mut rng, w, h);
        for (walls, kind, &wind) in [None, Some(&map)]
            .into_iter()
            .flat_map(|m| [Diffusion::Moore8, Diffusion::Vonneumann4].map(move |k| (m, k)))
            .flat_map(|(m, k)| winds.iter().map(move |u| (m, k, u)))
        {
            // A field as a tick leaves it: 0 on the walls.
            let wall = |p: usize| walls.is_some_and(|m| m.walls[p]);
            let v: Vec<f64> = (0..w * h).map(|p| if wall(p) { 0.0 } else { rng.random::<f64>() * 5.0 }).collect();
            let mut want = v.clone();
            diffuse(&mut want, w, 0.3, kind, &mut DiffusionScratch::default());
            transport::fix_and_advect(&mut want, &v, &torus, 0.3, kind, walls, Some(wind));
            let bits = |x: &[f64]| x.iter().map(|y| y.to_bits()).collect::<Vec<_>>();
            #[allow(unused_mut)]
            let mut tiers: Vec<(&str, WindKernel)> =
                vec![("dispatched", transport_wind_into), ("plain", transport_wind_into_body)];
            #[cfg(target_arch = "x86_64")]
            {
                if has_avx512() {
                    // SAFETY: the CPU has AVX-512, checked just above.
                    tiers.push(("AVX-512", |a, b, w, k, s, c, u| unsafe {
                        transport_wind_into_avx512(a, b, w, k, s, c, u)
                    }));
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, checked just above.
                    tiers
                        .push(("AVX2", |a, b, w, k, s, c, u| unsafe { transport_wind_into_avx2(a, b, w, k, s, c, u) }));
                }
            }
            let classes = walls.map(|m| &m.wall_class[..]);
            // One scratch for every tier: a reused scratch must not change the values.
            let mut scratch = DiffusionScratch::default();
            for (name, f) in tiers {
                let mut got = vec![f64::NAN; w * h];
                f(&v, &mut got, w, (0.3, kind), &mut scratch, classes, wind);
                assert_eq!(
                    bits(&got),
                    bits(&want),
                    "{name}, {w} x {h}, {kind:?}, wind {wind:?}, walls {}",
                    walls.is_some()
                );
            }
        }
    }
}
