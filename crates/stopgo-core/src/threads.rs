//! How many threads a pool gets: the count asked for (`--threads`, Python's
//! `threads=`), capped at what the work and the machine can use, so that a large
//! count never starts thousands of idle threads (whose stacks can exhaust memory:
//! `--threads 3000` under a memory limit). Every rayon pool built from a user's
//! count goes through [`capped`] ([`crate::study::worker_pool`] for runs in
//! parallel, [`for_vehicles`] for one run's steps). Results never depend on the
//! count, so capping changes nothing but the threads started.

/// A thread count as used, with what capped it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Threads {
    /// The count asked for (`None`: one per core).
    pub asked: Option<usize>,
    /// The count used: at least 1, at most `asked`, `work` and `cores`.
    pub used: usize,
    /// Pieces of work that can run at once (runs, rings, blocks of vehicles).
    pub work: usize,
    /// Threads the machine runs at once ([`available_cores`]).
    pub cores: usize,
}

/// Threads this process can run at once (`std::thread::available_parallelism`:
/// cores, less any affinity mask or CPU quota), 1 where unknown.
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `asked` threads (`None`: one per core) capped at `work` pieces of work and the
/// machine's cores ([`available_cores`]); at least 1.
pub fn capped(asked: Option<usize>, work: usize) -> Threads {
    capped_on(asked, work, available_cores())
}

/// [`capped`] on a machine of `cores` cores.
pub fn capped_on(asked: Option<usize>, work: usize, cores: usize) -> Threads {
    let cores = cores.max(1);
    let used = asked.unwrap_or(cores).min(work).min(cores).max(1);
    Threads {
        asked,
        used,
        work,
        cores,
    }
}

/// Threads for one run's steps of `vehicles` vehicles: the engine splits a step
/// into chunks of whole blocks of [`crate::engine::pass::BLOCK`] vehicles, so more threads
/// than blocks have nothing to do.
pub fn for_vehicles(asked: usize, vehicles: usize) -> Threads {
    capped(Some(asked), vehicles.div_ceil(crate::engine::pass::BLOCK))
}

impl Threads {
    /// Whether fewer threads are used than were asked for.
    pub fn is_capped(&self) -> bool {
        self.asked.is_some_and(|a| self.used < a)
    }

    /// A note for the user where the count was capped, naming `flag` (`--threads`)
    /// and a piece of work, singular and plural (`run`/`runs`):
    /// "--threads 3000: 2 used (2 runs, 2 cores)".
    pub fn note(&self, flag: &str, (one, many): (&str, &str)) -> Option<String> {
        let asked = self.asked.filter(|_| self.is_capped())?;
        let work = if self.work == 1 { one } else { many };
        let cores = if self.cores == 1 { "core" } else { "cores" };
        Some(format!(
            "{flag} {asked}: {} used ({} {work}, {} {cores})",
            self.used, self.work, self.cores
        ))
    }

    /// A rayon pool of [`Threads::used`] threads; `Err` (never a panic) where the
    /// threads cannot be started.
    pub fn pool(&self) -> crate::Result<rayon::ThreadPool> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(self.used)
            .build()
            .map_err(|e| {
                crate::StopgoError::Invalid(format!(
                    "cannot start {} worker threads: {e}",
                    self.used
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RUNS: (&str, &str) = ("run", "runs");

    #[test]
    fn the_count_is_capped_at_the_work_and_the_cores() {
        let t = capped_on(Some(3000), 2, 16);
        assert_eq!(t.used, 2);
        assert!(t.is_capped());
        assert_eq!(
            t.note("--threads", RUNS).as_deref(),
            Some("--threads 3000: 2 used (2 runs, 16 cores)")
        );
        assert_eq!(capped_on(Some(3000), 100, 4).used, 4);
        assert_eq!(
            capped_on(Some(8), 100, 1)
                .note("--threads", RUNS)
                .as_deref(),
            Some("--threads 8: 1 used (100 runs, 1 core)")
        );
        // Within both: as asked, no note.
        let t = capped_on(Some(2), 10, 4);
        assert_eq!(
            (t.used, t.is_capped(), t.note("--threads", RUNS)),
            (2, false, None)
        );
        // The default: one per core, within the work, never a note.
        assert_eq!(capped_on(None, 100, 4).used, 4);
        let t = capped_on(None, 3, 4);
        assert_eq!((t.used, t.note("--threads", RUNS)), (3, None));
        assert_eq!(
            capped_on(Some(8), 1, 4).note("--threads", RUNS).as_deref(),
            Some("--threads 8: 1 used (1 run, 4 cores)")
        );
        // Never 0, whatever the inputs.
        assert_eq!(capped_on(Some(0), 0, 0).used, 1);
        assert_eq!(capped_on(None, 0, 4).used, 1);
    }

    #[test]
    fn a_run_gets_no_more_threads_than_blocks_of_vehicles() {
        let b = crate::engine::pass::BLOCK;
        assert_eq!(for_vehicles(64, 22).used, 1);
        assert_eq!(for_vehicles(64, 22).work, 1);
        assert_eq!(for_vehicles(64, b + 1).work, 2);
        assert!(for_vehicles(2, 1_000_000).used <= 2);
        assert_eq!(for_vehicles(1, 1_000_000).used, 1);
    }

    #[test]
    fn a_capped_pool_has_the_threads_used() {
        let t = capped_on(Some(3000), 2, 2);
        assert_eq!(t.pool().unwrap().current_num_threads(), 2);
    }
}
