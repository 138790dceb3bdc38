//! Fuel consumption models: instantaneous fuel rate from speed and acceleration.
//!
//! Each model is a module of its own behind [`FuelModel`]. [`FuelSpec`] names
//! them in scenarios; `paper-fleet` assigns each vehicle of the paper's fleet
//! a CIRCLES class by make and model, optionally scaled by its EPA city rating.

use crate::vehicle::fleet::{paper_vehicle, FleetVehicle, PAPER_FLEET};
use serde::{Deserialize, Serialize};

pub mod circles;
pub mod fill;
pub mod vt_micro;

pub use circles::{Circles, CirclesClass};
pub use fill::FillModel;
pub use vt_micro::VtMicro;

/// A fuel model.
pub trait FuelModel: Send + Sync {
    /// Name of the model.
    fn name(&self) -> String;
    /// Fuel rate in litres per second at speed `v_mps` and acceleration `a_mps2`.
    fn rate_l_per_s(&self, v_mps: f64, a_mps2: f64) -> f64;
    /// Fuel rate in litres per hour (the data set's obd_fuel_rate unit).
    fn rate_l_per_h(&self, v_mps: f64, a_mps2: f64) -> f64 {
        3600.0 * self.rate_l_per_s(v_mps, a_mps2)
    }
    /// Writes the rate in l/h of each vehicle `i` of `members` at `v_mps[i]`, `a_mps2[i]`
    /// into `out[i]`: one call per group of vehicles sharing this model, the loop inside
    /// monomorphised ([`FuelGroup`]).
    fn rates_l_per_h(&self, members: &[usize], v_mps: &[f64], a_mps2: &[f64], out: &mut [f64]) {
        for &i in members {
            out[i] = self.rate_l_per_h(v_mps[i], a_mps2[i]);
        }
    }
    /// What identifies the model and its parameters: vehicles with equal keys share one
    /// [`FuelGroup`] (so it must name every parameter).
    fn key(&self) -> String;
    /// Consumption in l/100 km at a steady speed.
    fn steady_l_per_100km(&self, v_mps: f64) -> f64 {
        self.rate_l_per_s(v_mps, 0.0) / v_mps * 1e5
    }
}

/// A fuel model choice in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FuelSpec {
    /// No fuel model: obd_fuel_rate stays empty.
    None,
    /// VT-Micro for every vehicle.
    VtMicro {
        /// Acceleration clip below, in km/h/s (the cubic terms explode under hard braking).
        #[serde(default = "default_clip")]
        min_accel_kmh_per_s: f64,
        /// Acceleration clip above, in km/h/s (outside the model's calibration range).
        #[serde(default = "default_clip_max")]
        max_accel_kmh_per_s: f64,
    },
    /// One CIRCLES class for every vehicle.
    Circles {
        /// Vehicle class.
        class: CirclesClass,
    },
    /// The paper's fleet: a CIRCLES class per make and model; other vehicles are sedans.
    PaperFleet {
        /// Scale each vehicle by its EPA city rating over its class's median rating.
        #[serde(default)]
        scale_by_epa: bool,
    },
}

fn default_clip() -> f64 {
    vt_micro::DEFAULT_MIN_ACCEL_KMH_PER_S
}
fn default_clip_max() -> f64 {
    vt_micro::DEFAULT_MAX_ACCEL_KMH_PER_S
}

impl Default for FuelSpec {
    fn default() -> Self {
        FuelSpec::VtMicro {
            min_accel_kmh_per_s: default_clip(),
            max_accel_kmh_per_s: default_clip_max(),
        }
    }
}

/// Names of the fuel models, for messages.
pub const FUEL_MODEL_NAMES: &str = "none, vt-micro, circles, paper-fleet";

/// A model scaled by a constant factor.
struct Scaled<M: FuelModel> {
    inner: M,
    factor: f64,
}

impl<M: FuelModel> FuelModel for Scaled<M> {
    fn name(&self) -> String {
        format!("{} x{:.3}", self.inner.name(), self.factor)
    }
    fn rate_l_per_s(&self, v: f64, a: f64) -> f64 {
        self.factor * self.inner.rate_l_per_s(v, a)
    }
    fn key(&self) -> String {
        format!("{} x{:?}", self.inner.key(), self.factor)
    }
}

/// Vehicles that share one fuel model and its parameters (as drivers share a model
/// group): the engine evaluates each group with one call per frame.
pub struct FuelGroup {
    /// The model.
    pub model: Box<dyn FuelModel>,
    /// Vehicle indices (in driving order, increasing).
    pub members: Vec<usize>,
}

/// The CIRCLES class of a fleet vehicle, by make and model.
pub fn class_of(f: &FleetVehicle) -> CirclesClass {
    match f.model {
        "Silverado" | "Suburban" => CirclesClass::Pickup,
        "Grand Caravan" | "Escape Hybrid" => CirclesClass::MidsizeSuv,
        _ => CirclesClass::MidsizeSedan,
    }
}

/// Median EPA city rating of a class within the paper fleet, l/100 km.
pub fn class_median_epa_city(class: CirclesClass) -> f64 {
    let mut r: Vec<f64> = PAPER_FLEET
        .iter()
        .filter(|f| class_of(f) == class)
        .map(|f| f.epa_city_l_per_100km)
        .collect();
    r.sort_by(f64::total_cmp);
    let n = r.len();
    if n == 0 {
        return 1.0;
    }
    if n % 2 == 1 {
        r[n / 2]
    } else {
        0.5 * (r[n / 2 - 1] + r[n / 2])
    }
}

impl FuelSpec {
    /// Validates the parameters; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if let FuelSpec::VtMicro {
            min_accel_kmh_per_s,
            max_accel_kmh_per_s,
        } = self
        {
            if !(min_accel_kmh_per_s.is_finite() && *min_accel_kmh_per_s < 0.0) {
                return Err((
                    "min_accel_kmh_per_s",
                    format!("must be negative, got {min_accel_kmh_per_s}"),
                ));
            }
            if !(max_accel_kmh_per_s.is_finite() && *max_accel_kmh_per_s > 0.0) {
                return Err((
                    "max_accel_kmh_per_s",
                    format!("must be positive, got {max_accel_kmh_per_s}"),
                ));
            }
        }
        Ok(())
    }

    /// One model per vehicle id (fleet numbers for the paper fleet); `None` for no model.
    pub fn build(&self, vehicle_ids: &[u32], paper_fleet: bool) -> Option<Vec<Box<dyn FuelModel>>> {
        let mut out: Vec<Box<dyn FuelModel>> = Vec::with_capacity(vehicle_ids.len());
        for &id in vehicle_ids {
            match *self {
                FuelSpec::None => return None,
                FuelSpec::VtMicro {
                    min_accel_kmh_per_s,
                    max_accel_kmh_per_s,
                } => out.push(Box::new(VtMicro {
                    min_accel_kmh_per_s,
                    max_accel_kmh_per_s,
                })),
                FuelSpec::Circles { class } => out.push(Box::new(Circles::new(class))),
                FuelSpec::PaperFleet { scale_by_epa } => {
                    let fv = if paper_fleet { paper_vehicle(id) } else { None };
                    match fv {
                        Some(f) => {
                            let class = class_of(f);
                            let factor = if scale_by_epa {
                                f.epa_city_l_per_100km / class_median_epa_city(class)
                            } else {
                                1.0
                            };
                            out.push(Box::new(Scaled {
                                inner: Circles::new(class),
                                factor,
                            }));
                        }
                        None => out.push(Box::new(Circles::new(CirclesClass::MidsizeSedan))),
                    }
                }
            }
        }
        Some(out)
    }
}

impl FuelSpec {
    /// The models of [`FuelSpec::build`] grouped by [`FuelModel::key`], in order of first
    /// member (`None` without a fuel model).
    pub fn build_groups(&self, vehicle_ids: &[u32], paper_fleet: bool) -> Option<Vec<FuelGroup>> {
        let models = self.build(vehicle_ids, paper_fleet)?;
        let mut groups: Vec<(String, FuelGroup)> = Vec::new();
        for (i, m) in models.into_iter().enumerate() {
            let key = m.key();
            match groups.iter_mut().find(|(k, _)| *k == key) {
                Some((_, g)) => g.members.push(i),
                None => groups.push((
                    key,
                    FuelGroup {
                        model: m,
                        members: vec![i],
                    },
                )),
            }
        }
        Some(groups.into_iter().map(|(_, g)| g).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vehicles_sharing_a_model_share_a_group() {
        let ids: Vec<u32> = (1..=22).collect();
        let g = FuelSpec::default().build_groups(&ids, true).unwrap();
        assert_eq!(g.len(), 1);
        assert_eq!(g[0].members, (0..22).collect::<Vec<_>>());
        let g = FuelSpec::PaperFleet { scale_by_epa: true }
            .build_groups(&ids, true)
            .unwrap();
        let per_vehicle = FuelSpec::PaperFleet { scale_by_epa: true }
            .build(&ids, true)
            .unwrap();
        // Every vehicle is in exactly one group, whose model gives its own rates.
        let mut seen = [0; 22];
        for grp in &g {
            for &i in &grp.members {
                seen[i] += 1;
                let (v, a) = (7.0, 0.3);
                assert_eq!(
                    grp.model.rate_l_per_h(v, a).to_bits(),
                    per_vehicle[i].rate_l_per_h(v, a).to_bits()
                );
            }
        }
        assert!(seen.iter().all(|&k| k == 1));
        assert!(g.len() > 1 && g.len() < 22, "{} groups", g.len());
        let v: Vec<f64> = (0..22).map(|i| i as f64 * 0.5).collect();
        let a: Vec<f64> = (0..22).map(|i| (i as f64 - 11.0) * 0.1).collect();
        let mut out = vec![f64::NAN; 22];
        for grp in &g {
            grp.model.rates_l_per_h(&grp.members, &v, &a, &mut out);
        }
        for i in 0..22 {
            assert_eq!(out[i], per_vehicle[i].rate_l_per_h(v[i], a[i]));
        }
    }

    #[test]
    fn fleet_classes_and_scaling() {
        let models = FuelSpec::PaperFleet { scale_by_epa: true }
            .build(&[1, 3, 21], true)
            .unwrap();
        assert!(models[0].name().starts_with("circles-pickup"));
        assert!(models[1].name().starts_with("circles-midsize-sedan"));
        assert!(models[2].name().starts_with("circles-midsize-suv"));
        // The hybrid is rated far below its class and is scaled down.
        assert!(
            models[2].steady_l_per_100km(7.0)
                < Circles::new(CirclesClass::MidsizeSuv).steady_l_per_100km(7.0)
        );
        assert!(FuelSpec::None.build(&[1], true).is_none());
    }
}
