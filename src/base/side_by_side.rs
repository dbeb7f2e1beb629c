//! Long jobs side by side: one worker per thread (at most one per job),
//! each with a rayon pool of its own, takes the next job in the order given
//! until none is left. Autoencoder trainings run so: a training's matrix
//! products split the output, never a sum, over the threads of its pool,
//! so its bits do not depend on how many threads it gets, and on two cores
//! two single-threaded trainings get through more work than one training on
//! both (no thread waits for the other at every product).
//!
//! Two ways to share the threads ([`Sharing`]): fixed shares, each worker's
//! pool a fixed part of the threads; or shares that follow the jobs running,
//! each pool as large as all the threads and the jobs asking [`share`] how
//! many they may use now, so that the last job running gets every thread.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::base::error::Result;

/// How the workers of [`run`] share the threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sharing {
    /// Each worker's pool has a fixed share; jobs that do not divide evenly
    /// among the workers run last, on larger shares. For jobs whose parallel
    /// work cannot ask [`share`].
    Fixed,
    /// Each worker's pool has every thread, and the jobs' parallel work takes
    /// [`share`] of them: the threads over the jobs running now.
    Following,
}

/// The threads of one [`Sharing::Following`] run and its jobs running now.
struct Shares {
    threads: usize,
    running: AtomicUsize,
}

thread_local! {
    /// The [`Sharing::Following`] run whose job this thread is running, if any.
    static CURRENT: RefCell<Option<Arc<Shares>>> = const { RefCell::new(None) };
}

/// While alive, this thread's jobs belong to a run (`None`: to no
/// [`Sharing::Following`] run); dropped, even by a panicking job, the
/// thread's run is what it was before.
struct InRun(Option<Arc<Shares>>);

impl InRun {
    fn enter(shares: Option<Arc<Shares>>) -> Self {
        InRun(CURRENT.with(|c| c.replace(shares)))
    }
}

impl Drop for InRun {
    fn drop(&mut self) {
        let before = self.0.take();
        CURRENT.with(|c| *c.borrow_mut() = before);
    }
}

/// Inside a job of a [`Sharing::Following`] run, how many threads its next
/// piece of parallel work may use: the run's threads over the run's jobs
/// running now, at least one; `None` outside such a job (use the pool's).
/// Each run counts its own jobs, so runs side by side do not share counts.
pub fn share() -> Option<usize> {
    CURRENT.with(|c| {
        c.borrow()
            .as_ref()
            .map(|s| (s.threads / s.running.load(Ordering::SeqCst).max(1)).max(1))
    })
}

/// How many of `jobs` jobs run at once on `threads` threads: one per thread,
/// no more than there are jobs, at least one.
pub fn workers(threads: usize, jobs: usize) -> usize {
    threads.min(jobs).max(1)
}

/// Runs `run` on every job of `jobs`, up to [`workers`] of them at once, each
/// inside a rayon pool of its own, the threads shared as `sharing` says
/// (fixed shares differ by at most one thread); with one worker, in the
/// caller's pool, one job after another. Jobs start in the order given.
/// Returns the results in job order, or the error of the first job (in that
/// order) that failed: once a job has failed no worker takes a new one, and
/// the jobs already running finish first.
pub fn run<J: Sync, T: Send>(
    jobs: &[J],
    threads: usize,
    sharing: Sharing,
    run: impl Fn(&J) -> Result<T> + Sync,
) -> Result<Vec<T>> {
    run_all(jobs, threads, sharing, &run)
}

fn run_all<J: Sync, T: Send>(
    jobs: &[J],
    threads: usize,
    sharing: Sharing,
    run: &(dyn Fn(&J) -> Result<T> + Sync),
) -> Result<Vec<T>> {
    let w = workers(threads, jobs.len());
    let even = jobs.len() - jobs.len() % w;
    if sharing == Sharing::Fixed && even < jobs.len() && even > 0 {
        let mut out = run_all(&jobs[..even], threads, sharing, run)?;
        out.extend(run_all(&jobs[even..], threads, sharing, run)?);
        return Ok(out);
    }
    let size = |i: usize| match sharing {
        Sharing::Fixed => threads / w + usize::from(i < threads % w),
        Sharing::Following => threads,
    };
    let pools: Option<Vec<rayon::ThreadPool>> = (w > 1)
        .then(|| {
            (0..w)
                .map(|i| rayon::ThreadPoolBuilder::new().num_threads(size(i)).build().ok())
                .collect()
        })
        .flatten();
    // A pool the system refuses to build leaves the jobs to run one after another.
    let Some(pools) = pools else {
        return jobs.iter().map(run).collect();
    };
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let slots: Vec<Mutex<Option<Result<T>>>> = jobs.iter().map(|_| Mutex::new(None)).collect();
    let shares = (sharing == Sharing::Following).then(|| {
        Arc::new(Shares {
            threads,
            running: AtomicUsize::new(0),
        })
    });
    std::thread::scope(|s| {
        for pool in &pools {
            s.spawn(|| {
                while !failed.load(Ordering::SeqCst) {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { break };
                    if let Some(sh) = &shares {
                        sh.running.fetch_add(1, Ordering::SeqCst);
                    }
                    // The job runs on one of its pool's threads, which knows
                    // the run it belongs to while the job runs.
                    let result = pool.install(|| {
                        let _in_run = InRun::enter(shares.clone());
                        run(job)
                    });
                    if let Some(sh) = &shares {
                        sh.running.fetch_sub(1, Ordering::SeqCst);
                    }
                    if result.is_err() {
                        failed.store(true, Ordering::SeqCst);
                    }
                    *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(result);
                }
            });
        }
    });
    // Jobs start in order, so every job before a failed one has its result
    // and none after the last started one has.
    let mut out = Vec::with_capacity(jobs.len());
    for slot in slots {
        match slot.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(result) => out.push(result?),
            None => break,
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::error::Error;

    #[test]
    fn workers_are_one_per_thread_and_at_most_one_per_job() {
        assert_eq!(workers(2, 6), 2);
        assert_eq!(workers(2, 1), 1);
        assert_eq!(workers(8, 3), 3);
        assert_eq!(workers(1, 5), 1);
        assert_eq!(workers(4, 0), 1);
    }

    #[test]
    fn results_come_back_in_job_order_each_run_on_its_share_of_the_threads() {
        let jobs: Vec<u64> = (0..7).collect();
        for threads in [1, 2, 3, 5] {
            // Called from a pool of `threads`, as the fits are.
            let caller = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let out = caller
                .install(|| {
                    run(&jobs, threads, Sharing::Fixed, |&j| {
                        // Uneven lengths, so that the jobs finish out of order.
                        std::thread::sleep(std::time::Duration::from_millis(10 * (7 - j)));
                        Ok((j, rayon::current_num_threads()))
                    })
                })
                .unwrap();
            assert_eq!(out.iter().map(|r| r.0).collect::<Vec<_>>(), jobs, "threads {threads}");
            // 7 jobs on 2 threads: six side by side on one thread each, the
            // seventh on both; on 3: six on one each, the seventh on all
            // three; on 5: five on one each, the last two on three and two
            // (whichever worker takes which).
            let mut pools: Vec<usize> = out.iter().map(|r| r.1).collect();
            pools[5..].sort();
            let want = match threads {
                1 => vec![1; 7],
                2 => vec![1, 1, 1, 1, 1, 1, 2],
                3 => vec![1, 1, 1, 1, 1, 1, 3],
                _ => vec![1, 1, 1, 1, 1, 2, 3],
            };
            assert_eq!(pools, want, "threads {threads}");
        }
    }

    #[test]
    fn following_shares_give_the_last_job_running_every_thread() {
        // Three jobs on two threads: each sees a share of one thread while
        // another runs beside it, and the last, alone, both (its pool has
        // every thread). Job 0 is long, so jobs 1 and 2 run beside it in
        // turn; job 0 then finishes alone.
        let jobs: Vec<u64> = vec![0, 1, 2];
        let ms = |n| std::thread::sleep(std::time::Duration::from_millis(n));
        let seen = run(&jobs, 2, Sharing::Following, |&j| {
            // Both workers have taken their first job by then.
            ms(20);
            let mut shares = vec![(share(), rayon::current_num_threads())];
            let wait = if j == 0 { 400 } else { 100 };
            ms(wait);
            shares.push((share(), rayon::current_num_threads()));
            Ok(shares)
        })
        .unwrap();
        assert_eq!(seen[0][0], (Some(1), 2), "{seen:?}");
        assert_eq!(seen[0][1], (Some(2), 2), "job 0 ends alone: {seen:?}");
        assert_eq!(seen[1][0], (Some(1), 2), "{seen:?}");
        assert_eq!(share(), None, "outside a run");
    }

    #[test]
    fn two_following_runs_at_once_count_only_their_own_jobs() {
        // Two runs of two jobs on four threads, started together from two
        // threads: each job sees a share of two threads (its run's four over
        // its two jobs), not of one (four over the four jobs of both runs),
        // and neither run's end takes the other's shares away.
        let one = || {
            run(&[0u64, 1], 4, Sharing::Following, |_| {
                let ms = |n| std::thread::sleep(std::time::Duration::from_millis(n));
                ms(30);
                let during = share();
                ms(60);
                Ok((during, share(), rayon::current_num_threads()))
            })
            .unwrap()
        };
        let (a, b) = std::thread::scope(|s| {
            let a = s.spawn(one);
            let b = s.spawn(one);
            (a.join().unwrap(), b.join().unwrap())
        });
        for seen in [&a, &b] {
            for &(during, after, pool) in seen {
                assert_eq!((during, pool), (Some(2), 4), "{a:?} {b:?}");
                assert!(after.is_some(), "{a:?} {b:?}");
            }
        }
        assert_eq!(share(), None, "outside a run");
    }

    #[test]
    fn the_first_failure_in_job_order_is_returned_and_later_jobs_do_not_start() {
        let started = AtomicUsize::new(0);
        let jobs: Vec<usize> = (0..50).collect();
        let err = run(&jobs, 2, Sharing::Fixed, |&j| {
            started.fetch_add(1, Ordering::SeqCst);
            std::thread::sleep(std::time::Duration::from_millis(5));
            if j == 3 || j == 4 {
                Err(Error::Numerical(format!("job {j}")))
            } else {
                Ok(j)
            }
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "numerical failure: job 3");
        assert!(
            started.load(Ordering::SeqCst) < 10,
            "{} jobs started",
            started.load(Ordering::SeqCst)
        );
    }
}
