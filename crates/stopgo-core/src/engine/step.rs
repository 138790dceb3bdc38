//! The step: its stages in order, and runs of many steps.

use super::*;

impl Sim {
    /// Stage `sense`: gaps and leader speeds, along each lane on a road of several.
    pub(in crate::engine) fn sense_state(&mut self) {
        match &mut self.multilane {
            Some(ml) => ml.sense(&mut self.state),
            None => self.state.sense(&self.road),
        }
    }

    /// Advances one step; the output ticks that fall in it go to `observers`.
    ///
    /// Driving a run step by step, call each observer's `start` with
    /// [`Sim::run_info`] first; [`Sim::run`] does all of that.
    pub fn step(&mut self, observers: &mut [&mut dyn Observer]) -> Result<()> {
        self.step_with(observers, true)
    }

    /// [`Sim::step`]; a one-pass step writes the gap and leader-speed views only with
    /// `write_views` (off for the steps of [`Sim::advance`] before its last, where nothing
    /// can read them).
    pub(in crate::engine) fn step_with(
        &mut self,
        observers: &mut [&mut dyn Observer],
        write_views: bool,
    ) -> Result<()> {
        if self.finished() {
            return Ok(());
        }
        let mut sw = Stopwatch::start(self.timings_enabled);
        let n_stepped = self.state.len();
        let t = self.time_s();
        // The numeric guard, once a step: the state the last step left (a run that
        // fails here writes no file: its temporary output is removed). The fused
        // integrate pass has already checked it.
        if !self.state_finite {
            self.check_finite(t)?;
        }
        self.state_finite = false;
        stage_timeline(
            &mut self.timeline,
            &mut self.avs,
            &mut self.output,
            &self.state,
            t,
        );
        sw.lap(&mut self.timings, 0);
        // A collision that stops the run is looked for before the fused passes (unless the
        // last one-pass step saw every gap positive): the staged step then stops before
        // anything is written, as it always does.
        let fused = self.is_fused()
            && (self.collisions.policy == CollisionPolicy::Continue
                || self.gaps_positive
                || !pass::any_collision(&self.state.x_m, &self.state.length_m, self.road.seam_m()));
        self.gaps_positive = false;
        // Nothing between the stages (no AV, no recorded leader, no frame due): one pass
        // reads and writes the state once.
        let one_pass = fused
            && self.avs.slots.is_empty()
            && self.leader.is_none()
            && (observers.is_empty() || !self.tick_due());
        if one_pass {
            self.one_pass(t, write_views)?;
            sw.lap(&mut self.timings, 3);
            // Only the output clock moves (no frame is due, or nobody watches): it reads
            // no state.
            self.observe(observers, false)?;
        } else {
            self.staged_or_fused(observers, t, fused, &mut sw)?;
        }
        self.clock.steps += 1;
        if let Some(ml) = &mut self.multilane {
            ml.stage(
                &mut self.state,
                &self.humans,
                &self.avs,
                &mut self.counts,
                self.clock.t_s(),
            );
            sw.lap(&mut self.timings, 8);
        }
        if !self.road.is_ring() {
            self.boundaries(self.time_s());
        }
        if self.finished() {
            let t_end = self.time_s();
            self.check_finite(t_end)?;
            self.sense_state();
            stage_collisions(
                &mut self.collisions,
                &mut self.state,
                &self.road,
                self.multilane.as_deref(),
                t_end,
            )?;
            self.observe(observers, true)?;
        }
        if self.timings_enabled {
            self.timings.steps += 1;
            self.timings.vehicle_steps += n_stepped as u64;
        }
        Ok(())
    }

    /// Stages sense to integrate, fused where they can be, with the AV and observe stages
    /// between.
    pub(in crate::engine) fn staged_or_fused(
        &mut self,
        observers: &mut [&mut dyn Observer],
        t: f64,
        fused: bool,
        sw: &mut Stopwatch,
    ) -> Result<()> {
        if fused {
            // Stages sense, collisions, humans and noise in one pass (timed as `humans`).
            self.drivers_pass(t)?;
            sw.lap(&mut self.timings, 3);
        } else {
            self.sense_state();
            sw.lap(&mut self.timings, 1);
            stage_collisions(
                &mut self.collisions,
                &mut self.state,
                &self.road,
                self.multilane.as_deref(),
                t,
            )?;
            sw.lap(&mut self.timings, 2);
            stage_humans(
                &mut self.humans,
                &mut self.state,
                t,
                self.clock.dt_s,
                self.clock.steps,
                self.noise.key,
            );
            if !self.zones.is_empty() || any_active(&self.slowdowns, t) {
                stage_zones(
                    &self.zones,
                    &mut self.slowdowns,
                    &self.road,
                    &self.humans,
                    &mut self.state,
                    &mut self.zone_cap_mps,
                    t,
                    self.clock.dt_s,
                );
            } else {
                // No cap now (a slowdown that has ended leaves none behind).
                self.zone_cap_mps.clear();
            }
            sw.lap(&mut self.timings, 3);
            stage_noise(
                &mut self.noise,
                &self.humans,
                &mut self.state,
                self.clock.steps,
            );
            sw.lap(&mut self.timings, 4);
        }
        if let Some(l) = &self.leader {
            // The recorded leader (part of stage `av`): its speed at the step's end is the
            // series' there.
            // The leader drives at the front until it leaves: no search.
            let n = self.state.len();
            if n > 0 && self.state.ids[n - 1] == l.id {
                let i = n - 1;
                let v_end = l.series.speed_at(t + self.clock.dt_s + l.start_s);
                self.state.a_mps2[i] = (v_end - self.state.v_mps[i]) / self.clock.dt_s;
            }
        }
        if !self.avs.slots.is_empty() {
            stage_av(
                &mut self.avs,
                &mut self.state,
                &self.noise.state,
                &self.zone_cap_mps,
                &self.road,
                t,
                self.clock.dt_s,
            );
        }
        sw.lap(&mut self.timings, 5);
        self.observe(observers, false)?;
        sw.lap(&mut self.timings, 6);
        if fused {
            self.integrate_pass();
        } else {
            stage_integrate(
                &mut self.state,
                &mut self.noise,
                &self.avs,
                self.clock.dt_s,
                self.clock.steps,
            );
        }
        sw.lap(&mut self.timings, 7);
        Ok(())
    }

    /// An output tick falls in this step (the observe stage would build a frame).
    pub(in crate::engine) fn tick_due(&self) -> bool {
        let t = self.time_s();
        let tick_t = self.output.next_tick as f64 / self.output.hz;
        tick_t < t + self.clock.dt_s - 1e-9 && tick_t <= self.duration_s() + 1e-9
    }

    /// Advances `steps` steps (fewer at the end of the run), the output ticks that fall in
    /// them going to `observers`; returns the steps taken. The same trajectory as as many
    /// [`Sim::step`] calls, but only the last step writes the gaps ([`Sim::gaps_m`]) and
    /// leader speeds, which nothing can read between the steps: a step of a large ring then
    /// moves less memory. A collision that stops the run leaves the gaps of the state it
    /// stops at, as [`Sim::step`] does; a non-finite state that stops it (whose views are of
    /// no use) may leave the gaps and leader speeds of an earlier step than [`Sim::step`]
    /// would.
    pub fn advance(&mut self, steps: u64, observers: &mut [&mut dyn Observer]) -> Result<u64> {
        let first = self.clock.steps;
        let last = first.saturating_add(steps).min(self.clock.total_steps);
        while !self.finished() && self.clock.steps < last {
            let write_views = self.clock.steps + 1 >= last;
            self.step_with(observers, write_views)?;
        }
        Ok(self.clock.steps - first)
    }

    /// Runs to the end with `observers` watching; `progress` gets the fraction done now and then.
    pub fn run(
        &mut self,
        observers: &mut [&mut dyn Observer],
        progress: &mut dyn FnMut(f64),
    ) -> Result<RunOutcome> {
        self.run_loop(observers, progress, None)
    }

    /// [`Sim::run`] with `control` called before every step, to set the
    /// commands of AVs under the `external` controller ([`Sim::set_external_command`])
    /// from outside: a Python policy, a learned controller.
    pub fn run_controlled(
        &mut self,
        observers: &mut [&mut dyn Observer],
        progress: &mut dyn FnMut(f64),
        control: &mut dyn FnMut(&mut Sim) -> Result<()>,
    ) -> Result<RunOutcome> {
        self.run_loop(observers, progress, Some(control))
    }

    /// [`Sim::run_controlled`], or [`Sim::run`] without `control`: then nothing reads the
    /// views between steps, and the steps between progress reports go by [`Sim::advance`].
    pub(in crate::engine) fn run_loop(
        &mut self,
        observers: &mut [&mut dyn Observer],
        progress: &mut dyn FnMut(f64),
        mut control: Option<&mut Control<'_>>,
    ) -> Result<RunOutcome> {
        {
            let info = self.run_info();
            for o in observers.iter_mut() {
                o.start(&info)?;
            }
        }
        let every = (self.clock.total_steps / 200).max(1);
        while !self.finished() {
            match control.as_mut() {
                Some(control) => {
                    control(self)?;
                    self.step(observers)?;
                }
                None => {
                    let to_report = every - self.clock.steps % every;
                    self.advance(to_report, observers)?;
                }
            }
            if self.clock.steps.is_multiple_of(every) {
                progress(self.clock.steps as f64 / self.clock.total_steps as f64);
            }
        }
        let outcome = self.outcome();
        for o in observers.iter_mut() {
            o.finish(&outcome)?;
        }
        Ok(outcome)
    }

    /// Steps taken and collisions so far.
    pub fn outcome(&self) -> RunOutcome {
        RunOutcome {
            road: self.counts,
            steps: self.clock.steps,
            collisions: self.collisions.records.clone(),
        }
    }
}
