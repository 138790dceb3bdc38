//! Stage `integrate`: the ballistic update and velocity-kick noise.

use super::*;

/// Stage `integrate`: the ballistic update, then velocity-kick noise (the draw of step
/// `step` keyed by the vehicle's id).
pub(in crate::engine) fn stage_integrate(
    st: &mut VehicleState,
    noise: &mut DriverNoise,
    avs: &AvStack,
    dt: f64,
    step: u64,
) {
    for ((x, v), a) in st.x_m.iter_mut().zip(&mut st.v_mps).zip(&st.a_mps2) {
        let (xn, vn) = crate::vehicle::advance(*x, *v, *a, dt);
        *x = xn;
        *v = vn;
    }
    if noise.stepper.is_velocity_kick() {
        for i in 0..st.len() {
            let automated = avs.slot_of[i] != usize::MAX
                && avs.slots[avs.slot_of[i]]
                    .law
                    .controller
                    .as_ref()
                    .is_some_and(|c| c.actuation() == Actuation::Vehicle);
            let z = counter_rng::normal(noise.key, STREAM_DRIVER_NOISE, st.ids[i] - 1, step);
            let kick = noise.stepper.velocity_kick(z);
            if !automated {
                st.v_mps[i] = (st.v_mps[i] + kick).max(0.0);
            }
        }
    }
}
