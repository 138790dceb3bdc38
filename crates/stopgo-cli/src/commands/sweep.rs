//! `stopgo sweep`: a parameter grid over seeds on every core (or one shard of
//! it), resumable; `sweep merge` joins shard files; `sweep show` prints the
//! plan or one run's scenario.

use anyhow::{bail, Result};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;
use stopgo_core::study::sweep::{Shard, Sweep};
use stopgo_io::sweep::{merge, run_sweep, RunOptions};

/// The arguments of this command.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
    /// The sweep spec (TOML): base scenario, `seeds`, `[set]`, `[grid]`, `[zip]`.
    #[arg(required = true)]
    spec: Option<PathBuf>,
    /// Write the rows here (.csv or .parquet); the journal of a run in progress
    /// sits beside it (FILE.partial), and the same command resumes from it.
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Run only shard I of N (every N-th run, from run I - 1), e.g. 2/4.
    #[arg(long, value_parser = clap::value_parser!(Shard))]
    shard: Option<Shard>,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Merge shard files into the file one whole sweep writes.
    Merge {
        /// The shard files (.csv or .parquet), in any order.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// The merged file (.csv or .parquet).
        #[arg(long)]
        out: PathBuf,
        /// The sweep's spec: check that every run is there with its seed and parameters.
        #[arg(long)]
        spec: Option<PathBuf>,
    },
    /// Print the plan of a spec, or the scenario of one run (TOML, for `stopgo run`).
    Show {
        /// The sweep spec.
        spec: PathBuf,
        /// Print this run's scenario, seed included.
        #[arg(long)]
        run: Option<u64>,
    },
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    match a.command {
        Some(Sub::Merge { shards, out, spec }) => {
            let sw = spec.as_deref().map(Sweep::load).transpose()?;
            let m = merge(&shards, &out, sw.as_ref())?;
            eprintln!(
                "wrote {}: {} runs, {} rows from {} shard file(s)",
                out.display(),
                m.runs,
                m.rows,
                shards.len()
            );
            Ok(())
        }
        Some(Sub::Show { spec, run }) => {
            let sw = Sweep::load(&spec)?;
            match run {
                Some(r) => {
                    // A file for `stopgo run`: the events and intervals after a swept
                    // (shorter) duration_s never happen and would be refused in a file.
                    let mut sc = sw.scenario(r)?;
                    let cut = sc.cut_timeline_at_end();
                    if cut > 0 {
                        println!("# {cut} event(s)/interval(s) at or after duration_s left out: they never happen in this run");
                    }
                    print!("{}", sc.to_toml())
                }
                None => {
                    for l in sw.plan_lines() {
                        println!("{l}");
                    }
                }
            }
            Ok(())
        }
        None => {
            let (Some(spec), Some(out)) = (a.spec, a.out) else {
                bail!("a sweep needs SPEC and --out");
            };
            if a.threads == Some(0) {
                bail!("--threads must be at least 1");
            }
            let sw = Sweep::load(&spec)?;
            let opts = RunOptions {
                threads: a.threads,
                shard: a.shard.unwrap_or(Shard::WHOLE),
            };
            super::note_threads(
                &stopgo_core::threads::capped(a.threads, sw.shard_runs(opts.shard).len()),
                ("run", "runs"),
            );
            let start = Instant::now();
            let bar = std::io::stderr().is_terminal().then(|| {
                let b = indicatif::ProgressBar::new(0);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{bar:40} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                b
            });
            let result = run_sweep(&sw, &out, &opts, &|done, total| {
                if let Some(b) = &bar {
                    if b.length() != Some(total) {
                        b.set_length(total);
                        // Resumed runs do not count in the rate behind the ETA.
                        b.set_position(done);
                        b.reset_eta();
                    }
                    b.set_position(done);
                }
            });
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            let rep = result?;
            let shard = if opts.shard == Shard::WHOLE {
                String::new()
            } else {
                format!(" (shard {})", opts.shard)
            };
            let resumed = if rep.resumed > 0 {
                format!(", {} resumed from the journal", rep.resumed)
            } else {
                String::new()
            };
            eprintln!(
                "wrote {}: {} runs{shard}{resumed}, {} rows, {} collisions, {:.1} s",
                rep.out.display(),
                rep.runs,
                rep.rows,
                rep.collisions,
                start.elapsed().as_secs_f64()
            );
            Ok(())
        }
    }
}
