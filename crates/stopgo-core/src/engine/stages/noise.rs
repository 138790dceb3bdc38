//! Stage `noise`: driver noise, then the human acceleration bounds.

use super::*;

/// Stage `noise`: acceleration noise (vehicle `i`'s draw of step `step`), then the
/// human acceleration bounds.
pub(in crate::engine) fn stage_noise(
    noise: &mut DriverNoise,
    h: &HumanDrivers,
    st: &mut VehicleState,
    step: u64,
) {
    let (lo, hi) = (h.accel_min, h.accel_max);
    if noise.stepper.is_accel_noise() {
        let s = &noise.stepper;
        for (i, (a, w)) in st.a_mps2.iter_mut().zip(&mut noise.state).enumerate() {
            let z = counter_rng::normal(noise.key, STREAM_DRIVER_NOISE, i as u32, step);
            *a = (*a + s.accel_term(w, z)).clamp(lo, hi);
        }
    } else {
        for a in st.a_mps2.iter_mut() {
            *a = a.clamp(lo, hi);
        }
    }
}
