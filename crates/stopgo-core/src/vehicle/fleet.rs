//! The paper's vehicle fleet (appendix table, `shared/reference/fleet.csv`).

/// One vehicle of the paper's fleet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FleetVehicle {
    /// Fleet number 1-22 as in the paper's appendix.
    pub veh_num: u32,
    /// Model year.
    pub year: u32,
    /// Manufacturer.
    pub make: &'static str,
    /// Model name.
    pub model: &'static str,
    /// Length in metres.
    pub length_m: f64,
    /// EPA city rating in l/100 km.
    pub epa_city_l_per_100km: f64,
    /// EPA highway rating in l/100 km.
    pub epa_hwy_l_per_100km: f64,
}

const fn v(
    veh_num: u32,
    year: u32,
    make: &'static str,
    model: &'static str,
    length_m: f64,
    epa_city_l_per_100km: f64,
    epa_hwy_l_per_100km: f64,
) -> FleetVehicle {
    FleetVehicle {
        veh_num,
        year,
        make,
        model,
        length_m,
        epa_city_l_per_100km,
        epa_hwy_l_per_100km,
    }
}

/// The 22 vehicles of the paper (Experiments A and B use 1-21, C uses 1-22).
pub const PAPER_FLEET: [FleetVehicle; 22] = [
    v(1, 2013, "Chevrolet", "Silverado", 5.22, 15.67, 10.68),
    v(2, 2013, "Dodge", "Grand Caravan", 5.15, 13.83, 9.47),
    v(3, 2015, "Chevrolet", "Malibu", 4.86, 9.47, 6.53),
    v(4, 2012, "Chevrolet", "Malibu", 4.87, 10.69, 7.13),
    v(5, 2012, "Dodge", "Grand Caravan", 5.15, 13.83, 9.47),
    v(6, 2013, "Dodge", "Grand Caravan", 5.15, 13.83, 9.41),
    v(7, 2014, "Chevrolet", "Malibu", 4.86, 9.41, 6.53),
    v(8, 2016, "Chevrolet", "Malibu", 4.92, 8.71, 6.37),
    v(9, 2013, "Chevrolet", "Impala", 5.09, 13.07, 7.84),
    v(10, 2014, "Chevrolet", "Malibu", 4.86, 9.41, 6.53),
    v(11, 2016, "Chevrolet", "Malibu Limited", 4.86, 9.80, 6.92),
    v(12, 2015, "Chevrolet", "Suburban", 5.69, 14.71, 10.22),
    v(13, 2014, "Chevrolet", "Silverado", 5.21, 13.07, 9.80),
    v(14, 2014, "Dodge", "Grand Caravan", 5.15, 13.83, 9.41),
    v(15, 2012, "Chevrolet", "Malibu", 4.87, 10.70, 7.13),
    v(16, 2016, "Dodge", "Grand Caravan", 5.15, 13.83, 9.41),
    v(17, 2014, "Chevrolet", "Malibu", 4.86, 9.41, 6.53),
    v(18, 2012, "Chevrolet", "Malibu", 4.87, 10.70, 7.13),
    v(19, 2012, "Dodge", "Grand Caravan", 5.15, 13.83, 9.41),
    v(20, 2016, "Chevrolet", "Suburban", 5.70, 14.71, 10.22),
    v(21, 2009, "Ford", "Escape Hybrid", 4.44, 6.92, 7.84),
    v(22, 2012, "Dodge", "Grand Caravan", 5.15, 13.83, 9.41),
];

/// The fleet vehicle with number `veh_num` (1-22).
pub fn paper_vehicle(veh_num: u32) -> Option<&'static FleetVehicle> {
    PAPER_FLEET.iter().find(|f| f.veh_num == veh_num)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fleet_matches_reference_table() {
        assert_eq!(PAPER_FLEET.len(), 22);
        for (i, f) in PAPER_FLEET.iter().enumerate() {
            assert_eq!(f.veh_num as usize, i + 1);
        }
        let mean21: f64 = PAPER_FLEET[..21].iter().map(|f| f.length_m).sum::<f64>() / 21.0;
        assert!((mean21 - 5.05).abs() < 0.01, "mean length {mean21}");
        assert_eq!(paper_vehicle(21).unwrap().model, "Escape Hybrid");
    }
}
