//! The engine's step (BENCHMARKS.md): one `Sim::step` of a ring at the paper's density
//! (11.8 m per vehicle) with 22, 1,000, 100,000 and 1,000,000 vehicles, for OV-FTL with OU
//! noise and for IDM without noise, humans only and with one FollowerStopper AV per 22
//! (4.5 %), and `experiment-a` end to end with its online metrics, as `stopgo run` runs it.
//! `cargo bench -p stopgo-core --bench step` (filter: `-- ovftl_noise`); divan reports the
//! time per step and the vehicles per second (`Mitem/s`: M vehicle updates/s). OV-FTL with OU
//! noise also runs on 2 threads at 100,000 and 1,000,000 vehicles, and (`_advance`) as a
//! run steps: `Sim::advance` of 10 steps, of which only the last writes the views.

use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::behaviour::car_following::{HumanModelSpec, IdmParams};
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::{Scenario, Sim};

fn main() {
    divan::main();
}

const SIZES: [usize; 4] = [22, 1_000, 100_000, 1_000_000];

/// Which drivers and noise.
#[derive(Clone, Copy)]
enum Drivers {
    OvFtlNoise,
    IdmNoNoise,
}

/// `ring-large` resized to `n` vehicles at its density, long enough never to finish.
fn scenario(n: usize, drivers: Drivers, avs: bool) -> Scenario {
    let mut sc = Scenario::built_in("ring-large").expect("built-in");
    sc.vehicles.count = n;
    sc.road = stopgo_core::network::Road::ring(n as f64 * 11_818_181.8 / 1_000_000.0);
    sc.duration_s = 1.0e5;
    if let Drivers::IdmNoNoise = drivers {
        sc.human.model = HumanModelSpec::Idm(IdmParams::default());
        sc.noise = NoiseSpec::None;
    }
    if !avs {
        sc.groups.clear();
        sc.events.clear();
    }
    sc
}

/// A sim of `n` vehicles, 200 steps in (past the start from rest).
fn warm(n: usize, drivers: Drivers, avs: bool) -> Sim {
    let mut sim = Sim::new(&scenario(n, drivers, avs)).expect("valid scenario");
    for _ in 0..200usize.min(2_000_000 / n) {
        sim.step(&mut []).expect("no collision");
    }
    sim
}

fn bench_step(b: divan::Bencher, n: usize, drivers: Drivers, avs: bool) {
    bench_step_threads(b, n, drivers, avs, 1);
}

fn bench_step_threads(b: divan::Bencher, n: usize, drivers: Drivers, avs: bool, threads: usize) {
    let mut sim = warm(n, drivers, avs);
    sim.set_threads(threads).expect("thread pool");
    b.counter(divan::counter::ItemsCount::new(n))
        .bench_local(|| sim.step(&mut []).expect("no collision"));
}

#[divan::bench(args = SIZES, sample_count = 20, sample_size = 1)]
fn ovftl_noise_humans(b: divan::Bencher, n: usize) {
    bench_step(b, n, Drivers::OvFtlNoise, false);
}

#[divan::bench(args = SIZES, sample_count = 20, sample_size = 1)]
fn ovftl_noise_with_avs(b: divan::Bencher, n: usize) {
    bench_step(b, n, Drivers::OvFtlNoise, true);
}

#[divan::bench(args = SIZES, sample_count = 20, sample_size = 1)]
fn idm_humans(b: divan::Bencher, n: usize) {
    bench_step(b, n, Drivers::IdmNoNoise, false);
}

#[divan::bench(args = SIZES, sample_count = 20, sample_size = 1)]
fn idm_with_avs(b: divan::Bencher, n: usize) {
    bench_step(b, n, Drivers::IdmNoNoise, true);
}

/// OV-FTL with OU noise on 2 threads (`Sim::set_threads`; the same bits as on one).
#[divan::bench(args = [100_000, 1_000_000], sample_count = 20, sample_size = 1)]
fn ovftl_noise_humans_2_threads(b: divan::Bencher, n: usize) {
    bench_step_threads(b, n, Drivers::OvFtlNoise, false, 2);
}

/// Steps per `Sim::advance` call in the `_advance` benches.
const ADVANCE: u64 = 10;

/// `Sim::advance(ADVANCE)` of a warm sim on `threads` threads: steps as a run takes them,
/// only the last of each call writing the views.
fn bench_advance(b: divan::Bencher, n: usize, threads: usize) {
    let mut sim = warm(n, Drivers::OvFtlNoise, false);
    sim.set_threads(threads).expect("thread pool");
    b.counter(divan::counter::ItemsCount::new(n * ADVANCE as usize))
        .bench_local(|| sim.advance(ADVANCE, &mut []).expect("no collision"));
}

/// OV-FTL with OU noise, humans only, stepped as `Sim::run` and `Sim::advance` step
/// (the views written once per call of 10 steps).
#[divan::bench(args = SIZES, sample_count = 20, sample_size = 1)]
fn ovftl_noise_humans_advance(b: divan::Bencher, n: usize) {
    bench_advance(b, n, 1);
}

/// The same on 2 threads.
#[divan::bench(args = [100_000, 1_000_000], sample_count = 20, sample_size = 1)]
fn ovftl_noise_humans_advance_2_threads(b: divan::Bencher, n: usize) {
    bench_advance(b, n, 2);
}

/// `stopgo run experiment-a` without a file: the whole run with its online metrics.
#[divan::bench(sample_count = 10)]
fn experiment_a_end_to_end() -> f64 {
    let sc = Scenario::built_in("experiment-a").expect("built-in");
    let r = stopgo_core::study::simulate_online(
        &sc,
        &AnalyzeOptions::default(),
        &mut [],
        false,
        &mut |_| {},
    )
    .expect("experiment-a runs");
    r.summary.mean_speed_mps
}
