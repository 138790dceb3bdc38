//! Threads for one step's passes.

use super::*;

impl Sim {
    /// Steps each step's vehicles on `threads` threads (1: the calling thread alone), in
    /// chunks of whole blocks: the run's result is the same bits for any count. Applies
    /// where the fused passes do (stateless driver models, acceleration noise or none);
    /// a model with memory steps on one thread. `Err` if the pool cannot be started.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        let threads = threads.max(1);
        self.pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|k| format!("stopgo-step-{k}"))
                    .build()
                    .map_err(|e| StopgoError::Invalid(format!("--threads {threads}: {e}")))?,
            )
        } else {
            None
        };
        self.threads = threads;
        self.chunks = Self::chunks_of(self.state.len(), threads);
        Ok(())
    }

    /// Threads per step ([`Sim::set_threads`]).
    pub fn threads(&self) -> usize {
        self.threads
    }
}
