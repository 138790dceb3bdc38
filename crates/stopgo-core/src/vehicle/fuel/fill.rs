//! The model that fills the fuel samples a recorded file lacks.

use super::{Circles, CirclesClass, FuelModel, VtMicro};
use crate::error::StopgoError;

/// Which model fills missing `obd_fuel_rate` samples (recorded values are kept).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FillModel {
    /// VT-Micro with its default acceleration clips.
    #[default]
    VtMicro,
    /// CIRCLES, midsize sedan.
    CirclesSedan,
    /// CIRCLES, midsize SUV.
    CirclesSuv,
    /// CIRCLES, pickup.
    CirclesPickup,
    /// No filling: missing samples stay missing.
    None,
}

impl FillModel {
    /// Every choice, in the order of [`FillModel::NAMES`].
    pub const ALL: [FillModel; 5] = [
        FillModel::VtMicro,
        FillModel::CirclesSedan,
        FillModel::CirclesSuv,
        FillModel::CirclesPickup,
        FillModel::None,
    ];

    /// The names [`FillModel::from_str`](std::str::FromStr) accepts.
    pub const NAMES: [&'static str; 5] = [
        "vt-micro",
        "circles-sedan",
        "circles-suv",
        "circles-pickup",
        "none",
    ];

    /// The name of this choice.
    pub fn name(&self) -> &'static str {
        match self {
            FillModel::VtMicro => "vt-micro",
            FillModel::CirclesSedan => "circles-sedan",
            FillModel::CirclesSuv => "circles-suv",
            FillModel::CirclesPickup => "circles-pickup",
            FillModel::None => "none",
        }
    }

    /// The model, or `None` for no filling.
    pub fn build(&self) -> Option<Box<dyn FuelModel>> {
        match self {
            FillModel::VtMicro => Some(Box::new(VtMicro::default())),
            FillModel::CirclesSedan => Some(Box::new(Circles::new(CirclesClass::MidsizeSedan))),
            FillModel::CirclesSuv => Some(Box::new(Circles::new(CirclesClass::MidsizeSuv))),
            FillModel::CirclesPickup => Some(Box::new(Circles::new(CirclesClass::Pickup))),
            FillModel::None => None,
        }
    }
}

impl std::str::FromStr for FillModel {
    type Err = StopgoError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| StopgoError::Unknown {
                what: "fill model",
                name: s.to_string(),
                known: Self::NAMES.join(", "),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_build() {
        for (m, n) in FillModel::ALL.into_iter().zip(FillModel::NAMES) {
            assert_eq!(m.name(), n);
            assert_eq!(n.parse::<FillModel>().unwrap(), m);
            assert_eq!(m.build().is_some(), m != FillModel::None);
        }
        assert!(FillModel::CirclesSuv
            .build()
            .unwrap()
            .name()
            .starts_with("circles-midsize-suv"));
        assert!("circles".parse::<FillModel>().is_err());
    }
}
