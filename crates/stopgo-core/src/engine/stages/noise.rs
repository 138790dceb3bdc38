//! Stage `noise`: driver noise, then the human acceleration bounds.

use super::*;

/// Stage `noise`: acceleration noise (the draw of step `step` keyed by the vehicle's id,
/// which on a ring is its index plus one), then the human acceleration bounds.
pub(in crate::engine) fn stage_noise(
    noise: &mut DriverNoise,
    h: &HumanDrivers,
    st: &mut VehicleState,
    step: u64,
) {
    let (lo, hi) = (h.accel_min, h.accel_max);
    if noise.stepper.is_accel_noise() {
        let s = &noise.stepper;
        for ((a, w), id) in st.a_mps2.iter_mut().zip(&mut noise.state).zip(&st.ids) {
            let z = counter_rng::normal(noise.key, STREAM_DRIVER_NOISE, id - 1, step);
            *a = (*a + s.accel_term(w, z)).clamp(lo, hi);
        }
    } else {
        for a in st.a_mps2.iter_mut() {
            *a = a.clamp(lo, hi);
        }
    }
}
