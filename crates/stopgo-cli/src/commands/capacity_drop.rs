//! `stopgo study capacity-drop`: runs a scenario with loop detectors over seeds and
//! measures, per seed, the queue discharge rate downstream of a bottleneck against the
//! pre-queue maximum flow (the work in `stopgo_core::study::capacity_drop`), in two ways:
//! over the periods in which the upstream detector still sees the queue, and over every
//! period after the breakdown. Prints one CSV row per seed and the mean drops.

use anyhow::{anyhow, bail, Result};
use stopgo_core::study::capacity_drop::{detector_rows, measure, CapacityDropOptions};
use stopgo_core::study::MeanSd;
use stopgo_core::Scenario;

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario name (e.g. lane-drop) or a TOML file, with a `[detectors]` section.
    scenario: String,
    /// Index in `[detectors] positions_m` of the detector upstream of the bottleneck
    /// (where the queue shows).
    #[arg(long)]
    upstream: usize,
    /// Index of the detector downstream of the bottleneck (whose flow is measured).
    #[arg(long)]
    downstream: usize,
    /// A period is queued upstream when its space-mean speed is below this, m/s.
    #[arg(long, default_value_t = 20.0)]
    queue_speed: f64,
    /// Consecutive detector periods averaged for the pre-queue maximum flow.
    #[arg(long, default_value_t = 5)]
    window: usize,
    /// Time after the breakdown left out of the discharge rate, s.
    #[arg(long, default_value_t = 300.0)]
    skip: f64,
    /// The discharge rate's periods end by then, s (default: the run's end).
    #[arg(long)]
    until: Option<f64>,
    /// Number of seeds.
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
}

/// A number for a CSV cell (empty where there is none).
fn cell(x: Option<f64>, decimals: usize) -> String {
    x.map_or(String::new(), |x| format!("{x:.decimals$}"))
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    if a.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let last = a
        .first_seed
        .checked_add(a.seeds - 1)
        .ok_or_else(|| anyhow!("--first-seed + --seeds overflows"))?;
    let sc = Scenario::load(&a.scenario)?;
    let queued = CapacityDropOptions {
        upstream: a.upstream,
        downstream: a.downstream,
        queue_speed_mps: a.queue_speed,
        window: a.window,
        skip_s: a.skip,
        until_s: a.until,
        whole_queue: false,
    };
    let whole = CapacityDropOptions {
        whole_queue: true,
        ..queued
    };
    println!("seed,upstream_m,downstream_m,breakdown_s,pre_queue_max_veh_per_h,pre_queue_max_at_s,discharge_veh_per_h,discharge_periods,drop_percent,discharge_all_veh_per_h,discharge_all_periods,drop_all_percent");
    let (mut drops, mut drops_all) = (Vec::new(), Vec::new());
    for seed in a.first_seed..=last {
        let rows = detector_rows(
            &sc,
            seed,
            &[("upstream", a.upstream), ("downstream", a.downstream)],
        )?;
        let w = match measure(&rows, &whole) {
            Ok(w) => w,
            Err(e) => {
                eprintln!("seed {seed}: {e}");
                continue;
            }
        };
        let q = measure(&rows, &queued);
        if let Err(e) = &q {
            eprintln!("seed {seed}, queued periods only: {e}");
        }
        let q = q.ok();
        println!(
            "{seed},{},{},{},{:.1},{},{},{},{},{:.1},{},{:.2}",
            w.upstream_m,
            w.downstream_m,
            w.breakdown_s,
            w.pre_queue_max_veh_per_h,
            w.pre_queue_max_at_s,
            cell(q.map(|q| q.discharge_veh_per_h), 1),
            q.map_or(0, |q| q.discharge_periods),
            cell(q.map(|q| 100.0 * q.drop), 2),
            w.discharge_veh_per_h,
            w.discharge_periods,
            100.0 * w.drop
        );
        drops.extend(q.map(|q| 100.0 * q.drop));
        drops_all.push(100.0 * w.drop);
    }
    let show = |v: &[f64]| {
        let m = MeanSd::of(v);
        format!(
            "{:.2} % (sd {:.2}, {} seed(s))",
            m.mean,
            if m.sd.is_nan() { 0.0 } else { m.sd },
            v.len()
        )
    };
    eprintln!(
        "capacity drop: {} over the periods queued upstream, {} over every period after breakdown + skip; published: 6 % (Hall and Agyemang-Duah 1991), about 10 % (Cassidy and Bertini 1999), 7 % (HCM)",
        show(&drops),
        show(&drops_all)
    );
    Ok(())
}
