//! "Never change": every driver keeps its lane (the AVs' default, and a baseline).

use super::{LaneChanging, Situation};
use serde::{Deserialize, Serialize};

/// Drivers keep their lane.
pub struct Never;

/// The parameters of "never change": none.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeverParams {}

impl LaneChanging for Never {
    type Params = NeverParams;
    const NAME: &'static str = "never";
    fn decide(_p: &NeverParams, _s: &Situation) -> Option<f64> {
        None
    }
    fn never(_p: &NeverParams) -> bool {
        true
    }
    fn validate(_p: &NeverParams) -> Result<(), (&'static str, String)> {
        Ok(())
    }
}
