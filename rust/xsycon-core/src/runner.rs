//! Run many independent simulations in parallel (rayon) and hand each result to the
//! calling thread as it finishes. The caller writes, reports progress and may cancel: a
//! run in flight then stops at its next tick and is not handed over (a large world's run
//! can take minutes); every finished run was handed over, so nothing finished is lost,
//! and a resumed sweep runs the stopped ones again, with the same results (each is seeded).

use crate::config::Config;
use crate::error::{Error, Result};
use crate::sim::{Simulation, Summary};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// One run to do: a config and a seed.
#[derive(Debug, Clone, Copy)]
pub struct RunTask<'a> {
    pub config: &'a Config,
    pub seed: u64,
}

impl RunTask<'_> {
    /// Set up and run to the end.
    pub fn run(&self) -> Result<Summary> {
        Simulation::new(self.config.clone(), self.seed, false).map(|mut s| s.run())
    }

    /// [`RunTask::run`], stopping with `Err(Error::Interrupted)` at the first tick at which
    /// `cancel` is set.
    pub fn run_unless(&self, cancel: &AtomicBool) -> Result<Summary> {
        let mut sim = Simulation::new(self.config.clone(), self.seed, false)?;
        while sim.ended().is_none() {
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Interrupted);
            }
            sim.step();
        }
        Ok(sim.summary())
    }
}

/// The most worker threads [`run_parallel`] starts, whatever `jobs` asks.
pub const MAX_THREADS: usize = 1024;

/// Run tasks `0..count` (`task(i)` names run `i`) on `jobs` threads (at most `count` and
/// [`MAX_THREADS`]). `on_event(Some((i,
/// result)))` is called on the calling thread for each finished run, in completion
/// order, and `on_event(None)` at least every 100 ms while waiting (for Ctrl-C checks).
/// Returning `Break` stops new runs from starting and the runs in flight at their next
/// tick (those are not handed over); the function then returns `Err(Error::Interrupted)`. Each run is
/// independent and seeded, so results do not depend on `jobs`. Tasks are made one at a
/// time as workers take them, so a long task list costs no memory up front.
pub fn run_parallel<'a>(
    count: usize,
    jobs: usize,
    task: impl Fn(usize) -> RunTask<'a> + Sync,
    mut on_event: impl FnMut(Option<(usize, Result<Summary>)>) -> ControlFlow<()>,
) -> Result<()> {
    // More threads than runs would only wait, and spawning them (a huge `--jobs`) held
    // the calling thread for minutes before the first Ctrl-C check.
    let threads = jobs.clamp(1, count.clamp(1, MAX_THREADS));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Setup(format!("thread pool: {e}")))?;
    let cancel = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<(usize, Result<Summary>)>();
    let mut stopped = false;
    std::thread::scope(|scope| {
        let (cancel, task) = (&cancel, &task);
        scope.spawn(move || {
            pool.install(|| {
                use rayon::prelude::*;
                (0..count).into_par_iter().for_each_with(tx, |tx, i| {
                    if cancel.load(Ordering::Relaxed) {
                        return;
                    }
                    match task(i).run_unless(cancel) {
                        Err(Error::Interrupted) => {}
                        r => {
                            let _ = tx.send((i, r));
                        }
                    }
                });
            });
        });
        loop {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok((i, r)) => {
                    if on_event(Some((i, r))).is_break() {
                        stopped = true;
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if !stopped && on_event(None).is_break() {
                        stopped = true;
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
    });
    if stopped {
        Err(Error::Interrupted)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cancelling stops the runs in flight at their next tick: these runs would never end
    /// on their own (no tick limit, no quota), so without it the call would not return.
    /// None of them is handed over.
    #[test]
    fn cancelling_stops_the_runs_in_flight() {
        let config = Config { max_ticks: u32::MAX, de_quota: 0, ..Default::default() };
        let task = |i: usize| RunTask { config: &config, seed: i as u64 };
        let mut finished = 0;
        let r = run_parallel(4, 2, task, |e| {
            finished += e.is_some() as usize;
            // The first idle wake-up (100 ms in): the two runs started are in flight.
            if e.is_none() {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        assert!(matches!(r, Err(Error::Interrupted)), "{r:?}");
        assert_eq!(finished, 0);
    }

    /// A huge `jobs` starts no more threads than there are runs (asking rayon for
    /// usize::MAX threads would never finish), with the same results as one thread.
    #[test]
    fn a_huge_job_count_runs_like_a_small_one() {
        let config = Config { max_ticks: 50, ..Default::default() };
        let task = |i: usize| RunTask { config: &config, seed: i as u64 };
        let collect = |jobs: usize| {
            let mut got = vec![None; 3];
            run_parallel(3, jobs, task, |e| {
                if let Some((i, r)) = e {
                    got[i] = Some(r.unwrap().miss_rate.to_bits());
                }
                ControlFlow::Continue(())
            })
            .unwrap();
            got
        };
        assert_eq!(collect(1), collect(usize::MAX));
    }
}
