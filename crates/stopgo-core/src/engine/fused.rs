//! The fused passes as the engine drives them: one pass, the drivers' pass and the integrate pass, on one thread or split in chunks ([`pass`]).

use super::*;

impl Sim {
    /// Whether the fused passes give this run the staged step's bits: every condition
    /// they need, in one place (a feature the passes do not model adds its own here and
    /// runs the staged step).
    pub(in crate::engine) fn fusable(&self) -> bool {
        // Drivers with memory or chance, and velocity kicks, need the staged stages.
        let drivers = self.humans.groups.iter().all(|g| g.stateless())
            && !self.noise.stepper.is_velocity_kick();
        // The passes draw the acceleration noise by index (a block's group of draws), which
        // is the vehicle's id less one on a ring; an open road's vehicles come and go, so
        // its ids are not its indices.
        let noise = self.road.is_ring() || !self.noise.stepper.is_accel_noise();
        // Speed-limit zones and slowdowns act between the stages humans and noise.
        let caps = self.zones.is_empty() && self.slowdowns.is_empty();
        // The passes read each vehicle's leader as the next index: one lane.
        drivers && noise && caps && self.multilane.is_none()
    }

    /// The one-pass step ([`pass::OnePass`]): stages sense to noise and integrate.
    pub(in crate::engine) fn one_pass(&mut self, t: f64, write_views: bool) -> Result<()> {
        let n = self.state.len();
        if n == 0 {
            return Ok(());
        }
        let chunks = &self.chunks;
        let VehicleState {
            ids,
            length_m,
            x_m,
            v_mps,
            a_mps2,
            gap_m,
            v_lead_mps,
            ..
        } = &mut self.state;
        let seam_fix = drivers_inputs(
            x_m,
            v_mps,
            length_m,
            ids,
            &self.road,
            &self.humans,
            &self.noise,
            &self.collisions,
            self.clock.steps,
            t,
        )
        .vehicle_zero_fix();
        // Each chunk's last leader, as the step starts.
        let leader_after = |e: usize| {
            let e = if e < n { e } else { 0 };
            (x_m[e], v_mps[e])
        };
        let first = leader_after(n);
        let next: Vec<(f64, f64)> = if self.pool.is_some() && chunks.len() > 1 {
            chunks.iter().map(|&(_, e)| leader_after(e)).collect()
        } else {
            Vec::new()
        };
        let mut drivers = drivers_inputs(
            &[],
            &[],
            length_m,
            ids,
            &self.road,
            &self.humans,
            &self.noise,
            &self.collisions,
            self.clock.steps,
            t,
        );
        drivers.seam_fix = seam_fix;
        let one = pass::OnePass {
            drivers,
            dt_s: self.clock.dt_s,
            uniform_length_m: self.uniform_length_m,
            write_views,
        };
        let (mut finite, mut inner_positive) = (true, true);
        let copies = &mut self.block_copies;
        if copies.len() < chunks.len() {
            copies.resize_with(chunks.len(), Default::default);
        }
        match &self.pool {
            Some(pool) if chunks.len() > 1 => {
                use rayon::prelude::*;
                let cols = [
                    &mut x_m[..],
                    &mut v_mps[..],
                    &mut gap_m[..],
                    &mut v_lead_mps[..],
                    &mut a_mps2[..],
                    &mut self.noise.state[..],
                ];
                let parts: Vec<_> = chunks
                    .iter()
                    .zip(next)
                    .zip(split_chunks(chunks, cols))
                    .zip(copies.iter_mut())
                    .collect();
                let one = &one;
                let reports = pool.install(|| {
                    parts
                        .into_par_iter()
                        .map(|(((&(s, _), nx), [x, v, g, l, a, w]), c)| {
                            one.run_chunk(s, x, v, nx, g, l, a, w, c)
                        })
                        .collect::<Vec<_>>()
                });
                for r in reports {
                    let (report, f, g) = r?;
                    self.collisions.records.extend(report.records);
                    finite &= f;
                    inner_positive &= g;
                }
            }
            _ => {
                // One thread: no lists (the step allocates nothing).
                let (report, f, g) = one.run_chunk(
                    0,
                    x_m,
                    v_mps,
                    first,
                    gap_m,
                    v_lead_mps,
                    a_mps2,
                    &mut self.noise.state,
                    &mut copies[0],
                )?;
                self.collisions.records.extend(report.records);
                (finite, inner_positive) = (f, g);
            }
        }
        self.state_finite = finite;
        // The gaps the blocks could not see: each block's last vehicle (the ring's last
        // follows vehicle 0; an open road's has a free road), as the sense stage computes
        // them.
        if inner_positive {
            let st = &self.state;
            let ring = self.road.seam_m();
            let positive = |g: f64| g > 0.0;
            self.gaps_positive = (BLOCK..n)
                .step_by(BLOCK)
                .all(|e| positive(st.x_m[e] - st.x_m[e - 1] - st.length_m[e]))
                && positive(st.x_m[0] + ring - st.x_m[n - 1] - st.length_m[0]);
        }
        Ok(())
    }

    /// Chunks of whole blocks, at most one per thread: `(start, end)` vehicle ranges.
    pub(in crate::engine) fn chunks_of(n: usize, threads: usize) -> Vec<(usize, usize)> {
        let blocks = n.div_ceil(BLOCK);
        let per = blocks.div_ceil(threads.max(1)).max(1) * BLOCK;
        (0..n).step_by(per).map(|s| (s, (s + per).min(n))).collect()
    }

    /// The fused stages sense, collisions, humans and noise ([`crate::engine::pass`]).
    pub(in crate::engine) fn drivers_pass(&mut self, t: f64) -> Result<()> {
        if self.state.len() == 0 {
            return Ok(());
        }
        let chunks = &self.chunks;
        let VehicleState {
            ids,
            length_m,
            x_m,
            v_mps,
            a_mps2,
            gap_m,
            v_lead_mps,
            ..
        } = &mut self.state;
        let mut pass = drivers_inputs(
            x_m,
            v_mps,
            length_m,
            ids,
            &self.road,
            &self.humans,
            &self.noise,
            &self.collisions,
            self.clock.steps,
            t,
        );
        pass.seam_fix = pass.vehicle_zero_fix();
        let reports = match &self.pool {
            Some(pool) if chunks.len() > 1 => {
                use rayon::prelude::*;
                let cols = [
                    &mut gap_m[..],
                    &mut v_lead_mps[..],
                    &mut a_mps2[..],
                    &mut self.noise.state[..],
                ];
                let parts: Vec<_> = chunks.iter().zip(split_chunks(chunks, cols)).collect();
                let pass = &pass;
                pool.install(|| {
                    parts
                        .into_par_iter()
                        .map(|(&(s, _), [g, l, a, w])| pass.run_chunk(s, g, l, a, w))
                        .collect::<Vec<_>>()
                })
            }
            _ => {
                // One thread: no lists (the step allocates nothing).
                let r = pass.run_chunk(0, gap_m, v_lead_mps, a_mps2, &mut self.noise.state)?;
                self.collisions.records.extend(r.records);
                for f in r.fixes {
                    self.state.x_m[f.vehicle] = f.x_m;
                    self.state.v_mps[f.vehicle] = f.v_mps;
                }
                return Ok(());
            }
        };
        for r in reports {
            let r = r?;
            self.collisions.records.extend(r.records);
            for f in r.fixes {
                self.state.x_m[f.vehicle] = f.x_m;
                self.state.v_mps[f.vehicle] = f.v_mps;
            }
        }
        Ok(())
    }

    /// The fused stage integrate, which also checks the new state is finite.
    pub(in crate::engine) fn integrate_pass(&mut self) {
        let dt = self.clock.dt_s;
        let per = self.chunks.first().map_or(BLOCK, |c| c.1 - c.0);
        let st = &mut self.state;
        self.state_finite = match &self.pool {
            Some(pool) if st.len() > per => {
                use rayon::prelude::*;
                pool.install(|| {
                    st.x_m
                        .par_chunks_mut(per)
                        .zip(st.v_mps.par_chunks_mut(per))
                        .zip(st.a_mps2.par_chunks(per))
                        .map(|((x, v), a)| pass::integrate_chunk(x, v, a, dt))
                        .reduce(|| true, |p, q| p & q)
                })
            }
            _ => pass::integrate_chunk(&mut st.x_m, &mut st.v_mps, &st.a_mps2, dt),
        };
    }
}

/// Splits each of the vehicle arrays `cols` at the chunks' bounds (consecutive ranges
/// from 0): per chunk, its piece of every array.
pub(in crate::engine) fn split_chunks<'a, const K: usize>(
    chunks: &[(usize, usize)],
    mut cols: [&'a mut [f64]; K],
) -> Vec<[&'a mut [f64]; K]> {
    chunks
        .iter()
        .map(|&(s, e)| {
            std::array::from_fn(|k| {
                let (head, tail) = std::mem::take(&mut cols[k]).split_at_mut(e - s);
                cols[k] = tail;
                head
            })
        })
        .collect()
}

/// What the fused passes read besides the arrays they write: positions and speeds
/// (empty for the one-pass step, which owns them chunk by chunk), lengths, ids, the
/// drivers, the noise and the collision policy at step `step`, time `t`.
#[allow(clippy::too_many_arguments)]
pub(in crate::engine) fn drivers_inputs<'a>(
    x_m: &'a [f64],
    v_mps: &'a [f64],
    length_m: &'a [f64],
    ids: &'a [u32],
    road: &Road,
    humans: &'a HumanDrivers,
    noise: &DriverNoise,
    collisions: &CollisionLog,
    step: u64,
    t: f64,
) -> DriversPass<'a> {
    let (rho, scale) = noise.stepper.coefficients();
    DriversPass {
        x_m,
        v_mps,
        length_m,
        ids,
        ring_m: road.seam_m(),
        open: !road.is_ring(),
        groups: &humans.groups,
        rho,
        scale,
        accel_noise: noise.stepper.is_accel_noise(),
        key: noise.key,
        step,
        accel_min: humans.accel_min,
        accel_max: humans.accel_max,
        policy: collisions.policy,
        t_s: t,
        seam_fix: None,
    }
}
