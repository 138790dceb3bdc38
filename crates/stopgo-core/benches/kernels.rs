//! The engine's vectorised loops one by one (docs/engine.md, "Looking at the assembly"),
//! each over one block of 512 vehicles (in the L1 cache), at the SIMD level in use
//! (`STOPGO_SIMD=baseline` for the plain loops): the driver models' kernels, the noise
//! draw, sense and integrate. `cargo bench -p stopgo-core --bench kernels`; divan's
//! `Mitem/s` are M vehicles per second.

use stopgo_core::behaviour::car_following::{
    run_kernel, CarFollowing, Coefs, Idm, IdmParams, OvFtl, OvFtlParams, Ovm, OvmParams,
};
use stopgo_core::engine::pass;
use stopgo_core::random::counter_rng::key_of;

fn main() {
    println!("SIMD level: {}", stopgo_core::numeric::simd::level().name());
    divan::main();
}

const N: usize = pass::BLOCK;

/// A block's sensed inputs near the paper's ring: gaps about 7 m, speeds about 6 m/s.
fn inputs() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let gap = (0..N).map(|i| 6.0 + (i as f64 * 0.37).sin()).collect();
    let v = (0..N).map(|i| 6.0 + (i as f64 * 0.11).cos()).collect();
    let vl = (0..N).map(|i| 6.0 + (i as f64 * 0.13).sin()).collect();
    (gap, v, vl)
}

fn kernel<M: CarFollowing>(b: divan::Bencher, p: M::Params) {
    let (gap, v, vl) = inputs();
    let coefs = Coefs::Uniform(M::coef(&p));
    let mut out = vec![0.0; N];
    b.counter(divan::counter::ItemsCount::new(N))
        .bench_local(|| {
            run_kernel::<M>(&coefs, 0, &gap, &v, &vl, &mut out);
            divan::black_box(&out);
        });
}

#[divan::bench]
fn kernel_ov_ftl(b: divan::Bencher) {
    kernel::<OvFtl>(b, OvFtlParams::default());
}

#[divan::bench]
fn kernel_idm(b: divan::Bencher) {
    kernel::<Idm>(b, IdmParams::default());
}

#[divan::bench]
fn kernel_ovm(b: divan::Bencher) {
    kernel::<Ovm>(b, OvmParams::default());
}

/// The OU noise of a block: Philox draws, Box-Muller, the update and the bounds.
#[divan::bench]
fn noise_ou(b: divan::Bencher) {
    let mut a = vec![0.1; N];
    let mut w = vec![0.0; N];
    let mut step = 0u64;
    b.counter(divan::counter::ItemsCount::new(N))
        .bench_local(|| {
            step += 1;
            pass::noise_clamp_block(&mut a, &mut w, 0.99, 0.04, key_of(1), 0, step, -9.0, 3.0);
            divan::black_box(&w);
        });
}

#[divan::bench]
fn sense(b: divan::Bencher) {
    let x: Vec<f64> = (0..N).map(|i| i as f64 * 11.8).collect();
    let v = vec![6.0; N];
    let len = vec![4.5; N];
    let (mut gap, mut vl) = (vec![0.0; N], vec![0.0; N]);
    b.counter(divan::counter::ItemsCount::new(N))
        .bench_local(|| {
            pass::sense_block(&x, &v, &len, N as f64 * 11.8, 0, &mut gap, &mut vl);
            divan::black_box(&gap);
        });
}

#[divan::bench]
fn integrate(b: divan::Bencher) {
    let mut x: Vec<f64> = (0..N).map(|i| i as f64 * 11.8).collect();
    let mut v = vec![6.0; N];
    let a: Vec<f64> = (0..N).map(|i| (i as f64 * 0.3).sin() * 0.5).collect();
    b.counter(divan::counter::ItemsCount::new(N))
        .bench_local(|| {
            divan::black_box(pass::integrate_chunk(&mut x, &mut v, &a, 0.05));
        });
}
