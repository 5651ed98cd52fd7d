//! What a run reports (SPEC 9 and 10): the coverage histogram, the running sums behind
//! the metrics, the per-demand log, the per-tick credit the environment's rewards read,
//! and the [`Summary`] built from them.

use crate::torus::Torus;

/// Coverage histogram resolution (SPEC 9): 16 x 16 bins.
pub const COVERAGE_BINS: usize = 16;

/// One ended demand: the model's "DE log" row.
#[derive(Debug, Clone, PartialEq)]
pub struct DemandRecord {
    pub id: u32,
    pub pxcor: i32,
    pub pycor: i32,
    pub required_time: u32,
    pub t_create: u32,
    pub t_first: i64,
    pub t_done: u32,
    /// t_first - t_create, or -1 without contact.
    pub ttfr: i64,
    /// Time in system, t_done - t_create.
    pub latency: u32,
    pub missed: bool,
}

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// served + missed reached de_quota.
    Quota,
    /// ticks reached max_ticks.
    MaxTicks,
}

/// The reported metrics of a run (SPEC 10) and its counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub ticks: u32,
    pub spawned: u32,
    pub served: u32,
    pub missed: u32,
    pub service_throughput: f64,
    pub miss_rate: f64,
    pub mean_ttfr: f64,
    pub mean_latency: f64,
    pub energy_per_task: f64,
    pub coverage_entropy: f64,
    pub field_mean: f64,
    pub field_var: f64,
}

impl Summary {
    /// An all-zero summary (the sweep formats a run's key cells with it before it runs).
    pub fn empty() -> Summary {
        Summary {
            ticks: 0,
            spawned: 0,
            served: 0,
            missed: 0,
            service_throughput: 0.0,
            miss_rate: 0.0,
            mean_ttfr: 0.0,
            mean_latency: 0.0,
            energy_per_task: 0.0,
            coverage_entropy: 0.0,
            field_mean: 0.0,
            field_var: 0.0,
        }
    }

    /// Metric names, in the sweep CSV's order.
    pub const METRICS: [&'static str; 8] = [
        "service_throughput",
        "miss_rate",
        "mean_ttfr",
        "mean_latency",
        "energy_per_task",
        "coverage_entropy",
        "field_mean",
        "field_var",
    ];
    /// Metric values in the order of [`Summary::METRICS`].
    pub fn metric_values(&self) -> [f64; 8] {
        [
            self.service_throughput,
            self.miss_rate,
            self.mean_ttfr,
            self.mean_latency,
            self.energy_per_task,
            self.coverage_entropy,
            self.field_mean,
            self.field_var,
        ]
    }
    /// A metric by name (the metrics, plus ticks, spawned, served, missed).
    pub fn get(&self, name: &str) -> Option<f64> {
        if let Some(i) = Self::METRICS.iter().position(|m| *m == name) {
            return Some(self.metric_values()[i]);
        }
        Some(match name {
            "ticks" => self.ticks as f64,
            "spawned" => self.spawned as f64,
            "served" => self.served as f64,
            "missed" => self.missed as f64,
            _ => return None,
        })
    }
}

/// What each carrier earned in the last tick; the environment's reward reads it.
#[derive(Debug, Clone, Default)]
pub struct TickCredit {
    /// Service work done by each carrier (a carrier near two demands works on both).
    pub work: Vec<f64>,
    /// Each carrier's share of the demands completed (1 / |nearby| per completion).
    pub completions: Vec<f64>,
    /// Unit moves made by each carrier (0 or 1).
    pub moves: Vec<u32>,
    /// Demands missed this tick.
    pub missed: u32,
    /// Demands served this tick.
    pub served: u32,
}

/// Running sums behind the metrics.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tally {
    pub(crate) ttfr_sum: f64,
    pub(crate) ttfr_count: u64,
    pub(crate) latency_sum: f64,
    pub(crate) latency_count: u64,
    pub(crate) field_mean_sum: f64,
    pub(crate) field_var_sum: f64,
    pub(crate) field_samples: u64,
}

/// The coverage histogram (SPEC 9): visits per 16 x 16 bin, and each patch's bin.
#[derive(Debug, Clone)]
pub struct Coverage {
    pub(crate) counts: Vec<u64>,
    pub(crate) bin_of_patch: Vec<u16>,
    /// The bin of each column, and of each row times COVERAGE_BINS: a patch's bin is the
    /// sum (`bin_of_patch` is built from them).
    bin_of_column: Vec<u16>,
    bin_of_row: Vec<u16>,
}

impl Coverage {
    pub fn new(torus: &Torus) -> Coverage {
        let bin = |i: usize, size: usize| {
            let w = size as f64 / COVERAGE_BINS as f64;
            ((i as f64 / w).floor() as i64).clamp(0, COVERAGE_BINS as i64 - 1) as u16
        };
        let bin_of_column: Vec<u16> = (0..torus.width).map(|x| bin(x, torus.width)).collect();
        let bin_of_row: Vec<u16> = (0..torus.height).map(|y| bin(y, torus.height) * COVERAGE_BINS as u16).collect();
        let bin_of_patch = (0..torus.num_patches())
            .map(|i| {
                let (x, y) = torus.column_row(i);
                bin_of_row[y] + bin_of_column[x]
            })
            .collect();
        Coverage { counts: vec![0; COVERAGE_BINS * COVERAGE_BINS], bin_of_patch, bin_of_column, bin_of_row }
    }

    /// One visit of each of `patches`: [`Coverage::bump`] for each, from the bins of the
    /// columns and rows (a few kB, in cache) rather than the per-patch table, whose
    /// lines a large world would fetch from memory.
    pub fn bump_each(&mut self, torus: &Torus, patches: impl IntoIterator<Item = u32>) {
        for p in patches {
            let (x, y) = torus.column_row(p as usize);
            self.counts[(self.bin_of_row[y] + self.bin_of_column[x]) as usize] += 1;
        }
    }

    /// One visit of `patch`.
    #[inline]
    pub fn bump(&mut self, patch: usize) {
        self.counts[self.bin_of_patch[patch] as usize] += 1;
    }

    /// -sum p ln p over the bins (0 before any visit).
    pub fn entropy(&self) -> f64 {
        let total: u64 = self.counts.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let h = -self
            .counts
            .iter()
            .filter(|&&c| c > 0)
            .map(|&c| {
                let p = c as f64 / total as f64;
                p * p.ln()
            })
            .sum::<f64>();
        h.max(0.0)
    }
}

/// Everything a run tallies: counts, running sums, coverage, the log and the credit.
#[derive(Debug, Clone)]
pub struct Metrics {
    pub(crate) spawned: u32,
    pub(crate) served: u32,
    pub(crate) missed: u32,
    pub(crate) tally: Tally,
    pub(crate) coverage: Coverage,
    pub(crate) log: Option<Vec<DemandRecord>>,
    pub(crate) credit: TickCredit,
}

impl Metrics {
    pub fn new(torus: &Torus, num_carriers: usize, record_events: bool) -> Metrics {
        Metrics {
            spawned: 0,
            served: 0,
            missed: 0,
            tally: Tally::default(),
            coverage: Coverage::new(torus),
            log: record_events.then(Vec::new),
            credit: TickCredit {
                work: vec![0.0; num_carriers],
                completions: vec![0.0; num_carriers],
                moves: vec![0; num_carriers],
                missed: 0,
                served: 0,
            },
        }
    }

    /// Clear the per-tick credit before a tick's moves.
    pub(crate) fn clear_credit(&mut self) {
        let c = &mut self.credit;
        c.work.fill(0.0);
        c.completions.fill(0.0);
        c.moves.fill(0);
        c.missed = 0;
        c.served = 0;
    }

    /// Record a demand that ended at `ticks` (SPEC 8.4-8.5): TiS always, TTFR if it had
    /// contact, the served or missed count, and its log row.
    pub(crate) fn record_end(&mut self, d: &crate::demands::Demand, ticks: u32, missed: bool) {
        let latency = ticks - d.t_create;
        let ttfr = if d.t_first >= 0 { d.t_first - d.t_create as i64 } else { -1 };
        if ttfr >= 0 {
            self.tally.ttfr_sum += ttfr as f64;
            self.tally.ttfr_count += 1;
        }
        self.tally.latency_sum += latency as f64;
        self.tally.latency_count += 1;
        if missed {
            self.missed += 1;
            self.credit.missed += 1;
        } else {
            self.served += 1;
            self.credit.served += 1;
        }
        if let Some(log) = &mut self.log {
            log.push(DemandRecord {
                id: d.id,
                pxcor: d.pxcor,
                pycor: d.pycor,
                required_time: d.required_time,
                t_create: d.t_create,
                t_first: d.t_first,
                t_done: ticks,
                ttfr,
                latency,
                missed,
            });
        }
    }

    /// Add one tick's mean and sample variance (n - 1) of phi_de from its sums (SPEC 9).
    pub(crate) fn sample_field(&mut self, (sum, sumsq): (f64, f64), n: usize) {
        let n = n as f64;
        let mean = sum / n;
        let var = ((sumsq - sum * sum / n) / (n - 1.0)).max(0.0);
        self.tally.field_mean_sum += mean;
        self.tally.field_var_sum += var;
        self.tally.field_samples += 1;
    }

    /// The reported metrics after `ticks` ticks with `energy` spent in all (SPEC 10: unit
    /// moves; with `[battery]`, charge).
    pub fn summary(&self, ticks: u32, energy: f64) -> Summary {
        let mean_or = |sum: f64, count: u64| if count > 0 { sum / count as f64 } else { -1.0 };
        let samples = self.tally.field_samples.max(1) as f64;
        Summary {
            ticks,
            spawned: self.spawned,
            served: self.served,
            missed: self.missed,
            service_throughput: self.served as f64 / ticks.max(1) as f64,
            miss_rate: self.missed as f64 / self.spawned.max(1) as f64,
            mean_ttfr: mean_or(self.tally.ttfr_sum, self.tally.ttfr_count),
            mean_latency: mean_or(self.tally.latency_sum, self.tally.latency_count),
            energy_per_task: energy / self.served.max(1) as f64,
            coverage_entropy: self.coverage.entropy(),
            field_mean: self.tally.field_mean_sum / samples,
            field_var: self.tally.field_var_sum / samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// bump_each (the bins of columns and rows) counts each patch where bump (the
    /// per-patch table) does, on odd, even, narrow and large worlds.
    #[test]
    fn bump_each_is_bump_for_each_patch() {
        for (w, h) in [(33, 33), (4, 6), (1, 7), (17, 3), (1025, 9)] {
            let torus = Torus::new(w, h);
            let patches: Vec<u32> = (0..torus.num_patches() as u32).chain([0, 5 % (w * h) as u32]).collect();
            let (mut each, mut one) = (Coverage::new(&torus), Coverage::new(&torus));
            each.bump_each(&torus, patches.iter().copied());
            patches.iter().for_each(|&p| one.bump(p as usize));
            assert_eq!(each.counts, one.counts, "{w} x {h}");
            assert!(one.counts.iter().any(|&c| c > 0));
        }
    }
}
