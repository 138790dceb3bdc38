//! What a running simulation shows: time, state, AVs, settings.

use super::*;

impl Sim {
    /// Scenario name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Current time in s.
    pub fn time_s(&self) -> f64 {
        self.clock.t_s()
    }
    /// Duration of the scenario in s.
    pub fn duration_s(&self) -> f64 {
        self.clock.duration_s()
    }
    /// Step size in s.
    pub fn step_s(&self) -> f64 {
        self.clock.dt_s
    }
    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.clock.steps
    }
    /// True once the scenario's duration is reached.
    pub fn finished(&self) -> bool {
        self.clock.finished()
    }
    /// The road.
    pub fn road(&self) -> Road {
        self.road
    }
    /// Number of vehicles.
    pub fn len(&self) -> usize {
        self.state.len()
    }
    /// True when the road holds no vehicle (never on a ring; an open road may be empty).
    pub fn is_empty(&self) -> bool {
        self.state.len() == 0
    }
    /// The vehicles' state.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }
    /// Vehicle ids in driving order.
    pub fn vehicle_ids(&self) -> &[u32] {
        &self.state.ids
    }
    /// Vehicle lengths in m.
    pub fn lengths_m(&self) -> &[f64] {
        &self.state.length_m
    }
    /// Front-bumper positions (unwrapped) in m.
    pub fn positions_m(&self) -> &[f64] {
        &self.state.x_m
    }
    /// Speeds in m/s.
    pub fn speeds_mps(&self) -> &[f64] {
        &self.state.v_mps
    }
    /// Accelerations applied in the last step, m/s^2.
    pub fn accels_mps2(&self) -> &[f64] {
        &self.state.a_mps2
    }
    /// Gaps to the leaders in m (as of the last step's start).
    pub fn gaps_m(&self) -> &[f64] {
        &self.state.gap_m
    }
    /// Roles in driving order.
    pub fn roles(&self) -> &[Role] {
        &self.state.roles
    }
    /// Collisions recorded so far.
    pub fn collisions(&self) -> &[CollisionRecord] {
        &self.collisions.records
    }
    /// Each vehicle's lane side by side, by index (None on a one-lane road: all on lane 0).
    pub fn lanes_of(&self) -> Option<&[u8]> {
        self.multilane.as_ref().map(|ml| ml.orders.lane_column())
    }
    /// Each vehicle's leader on its lane, by index (None: a free road ahead).
    pub fn leader_index(&self, i: usize) -> Option<usize> {
        match &self.multilane {
            Some(ml) => ml.orders.leader(i),
            None => self.road.leader_of(i, self.len()),
        }
    }
    /// The lane changes so far, in order (none on a one-lane road).
    pub fn lane_changes(&self) -> &[crate::engine::multilane::LaneChangeRecord] {
        self.multilane.as_ref().map_or(&[], |ml| &ml.records)
    }

    /// True where the fused passes apply to this run ([`crate::engine::pass`]).
    pub fn is_fused(&self) -> bool {
        self.fusable && !self.force_staged
    }

    /// Tests that change the state from outside a step: the checks the last step did no
    /// longer hold.
    #[cfg(test)]
    pub(in crate::engine) fn state_changed(&mut self) {
        self.state_finite = false;
        self.gaps_positive = false;
    }

    /// Runs the staged step even where the fused passes apply (for comparing the two).
    #[doc(hidden)]
    pub fn force_staged(&mut self, on: bool) {
        self.force_staged = on;
    }

    /// Turns the per-stage wall-time counters on or off.
    pub fn enable_timings(&mut self, on: bool) {
        self.timings_enabled = on;
    }
    /// The per-stage wall-time counters.
    pub fn timings(&self) -> &StageTimings {
        &self.timings
    }
    /// Name of the controller driving vehicle `id` ("human" when manual).
    pub fn controller_of(&self, id: u32) -> &'static str {
        self.slot(id).map(|s| s.law.name).unwrap_or("human")
    }
    /// The commanded velocity of AV `id` at its last control tick.
    pub fn commanded_velocity(&self, id: u32) -> Option<f64> {
        self.slot(id).map(|s| s.law.v_cmd_mps)
    }
    /// The set point U of AV `id`, if it has one.
    pub fn set_point(&self, id: u32) -> Option<f64> {
        self.slot(id).and_then(|s| s.set_point.u_mps)
    }

    pub(in crate::engine) fn index_of(&self, id: u32) -> Option<usize> {
        let i = id.checked_sub(1)? as usize;
        if self.state.ids.get(i) == Some(&id) {
            return Some(i);
        }
        // An open road's ids decrease along the driving order (the newest is at index 0).
        self.state.ids.iter().position(|&x| x == id)
    }

    pub(in crate::engine) fn slot(&self, id: u32) -> Option<&AvSlot> {
        self.index_of(id)
            .and_then(|i| self.avs.slots.get(self.avs.slot_of[i]))
    }

    /// What observers learn before the first frame.
    pub fn run_info(&self) -> RunInfo<'_> {
        RunInfo {
            name: &self.name,
            seed: self.seed,
            road: self.road,
            ids: &self.state.ids,
            lengths_m: &self.state.length_m,
            roles: &self.state.roles,
            output_hz: self.output.hz,
            duration_s: self.duration_s(),
            frames: self.frames(),
            has_fuel: self.output.fuel.is_some(),
            lanes: &self.lanes,
        }
    }

    /// Number of output frames of the whole run.
    pub fn frames(&self) -> u64 {
        self.output.frames
    }

    /// Sets the command of an AV under the `external` controller (m/s).
    pub fn set_external_command(&mut self, id: u32, v_cmd_mps: f64) -> Result<()> {
        let i = self
            .index_of(id)
            .ok_or_else(|| StopgoError::Invalid(format!("no vehicle {id}")))?;
        self.set_external_command_at(i, v_cmd_mps)
    }

    /// [`Sim::set_external_command`] for the vehicle at index `i` of the state's arrays
    /// (driving order now), without looking its id up: for callers that command many AVs
    /// a step and know their indices (an open road's ids are found by a search).
    pub fn set_external_command_at(&mut self, i: usize, v_cmd_mps: f64) -> Result<()> {
        let id = *self
            .state
            .ids
            .get(i)
            .ok_or_else(|| StopgoError::Invalid(format!("no vehicle at index {i}")))?;
        let k = self.avs.slot_of[i];
        if k == usize::MAX {
            return Err(StopgoError::Invalid(format!(
                "vehicle {id} is not an AV in this scenario"
            )));
        }
        if !(v_cmd_mps.is_finite() && v_cmd_mps >= 0.0) {
            return Err(StopgoError::Invalid(format!(
                "command must be >= 0 m/s, got {v_cmd_mps}"
            )));
        }
        match self.avs.slots[k].law.controller.as_mut() {
            Some(c)
                if c.name()
                    == <crate::control::laws::External as crate::control::laws::ControlLaw>::NAME =>
            {
                c.set_external_command(v_cmd_mps);
                Ok(())
            }
            _ => Err(StopgoError::Invalid(format!(
                "vehicle {id} is not under the external controller now"
            ))),
        }
    }
}
