//! The numeric guard: a NaN or an infinity in the state stops the run, naming it.

use super::*;

impl Sim {
    /// The numeric guard: every position, speed and acceleration is finite, or the
    /// error names the first vehicle that is not, the time and the model or
    /// controller driving it.
    pub(in crate::engine) fn check_finite(&self, t: f64) -> Result<()> {
        let st = &self.state;
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        if finite(&st.x_m) && finite(&st.v_mps) && finite(&st.a_mps2) {
            return Ok(());
        }
        for i in 0..st.len() {
            let (x, v, a) = (st.x_m[i], st.v_mps[i], st.a_mps2[i]);
            if x.is_finite() && v.is_finite() && a.is_finite() {
                continue;
            }
            let (quantity, value) = if !x.is_finite() {
                ("position_m", x)
            } else if !v.is_finite() {
                ("speed_mps", v)
            } else {
                ("accel_mps2", a)
            };
            let id = st.ids[i];
            let model = match self.controller_of(id) {
                "human" => self
                    .humans
                    .groups
                    .iter()
                    .find(|g| g.members().binary_search(&i).is_ok())
                    .map_or("human", |g| g.model_name()),
                law => law,
            };
            return Err(StopgoError::NonFinite {
                t_s: t,
                vehicle_id: id,
                model: model.to_string(),
                quantity,
                value,
            });
        }
        Ok(())
    }
}
