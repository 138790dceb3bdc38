//! `stopgo stability`'s output: a ring's linear stability as text or JSON.

use stopgo_core::analysis::stability::RingStability;

fn num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// The analysis as JSON: the keys of docs/models.md ("Linear stability").
pub fn stability_json(r: &RingStability) -> String {
    let top = r.most_unstable;
    let eig: Vec<serde_json::Value> = r
        .eigenvalues
        .iter()
        .map(
            |m| serde_json::json!({"mode": m.mode, "re": num(m.lambda.re), "im": num(m.lambda.im)}),
        )
        .collect();
    serde_json::json!({
        "model": r.model,
        "reaction_s": num(r.reaction_s),
        "ring_length_m": num(r.ring.ring_length_m),
        "vehicles": r.ring.vehicles,
        "vehicle_length_m": num(r.ring.vehicle_length_m),
        "density_veh_per_km": num(r.ring.density_veh_per_km()),
        "equilibrium_speed_mps": num(r.equilibrium_speed_mps),
        "equilibrium_gap_m": num(r.equilibrium_gap_m),
        "partials": {"fs": num(r.partials.fs), "fdv": num(r.partials.fdv), "fv": num(r.partials.fv)},
        "string_stability": num(r.string_stability),
        "string_stable": r.string_stability >= 0.0,
        "unstable": r.unstable,
        "max_growth_rate_per_s": num(r.max_growth_rate_per_s()),
        "most_unstable_mode": top.mode,
        "angular_frequency_rad_per_s": num(top.lambda.im.abs()),
        "period_s": r.period_s.map(num),
        "wave_speed_mps": r.wave_speed_mps.map(num),
        "unstable_density_range_veh_per_km": r
            .unstable_density_range_veh_per_km
            .map(|(lo, hi)| serde_json::json!([num(lo), num(hi)])),
        "unstable_density_range_at_scan_limit": r
            .unstable_density_range_veh_per_km
            .map(|_| {
                let (lo, hi) = r.unstable_density_range_at_scan_limit;
                serde_json::json!([lo, hi])
            }),
        "eigenvalues": eig,
    })
    .to_string()
}

/// The analysis as a few lines of text.
pub fn stability_text(r: &RingStability) -> String {
    let p = r.partials;
    let mut s = format!(
        "model: {}{}\nring: {} vehicles of {} m on {} m ({:.2} veh/km)\n",
        r.model,
        if r.reaction_s > 0.0 {
            format!(" (reaction time {} s)", r.reaction_s)
        } else {
            String::new()
        },
        r.ring.vehicles,
        r.ring.vehicle_length_m,
        r.ring.ring_length_m,
        r.ring.density_veh_per_km()
    );
    s += &format!(
        "uniform flow: speed {:.4} m/s at gap {:.4} m\n",
        r.equilibrium_speed_mps, r.equilibrium_gap_m
    );
    s += &format!(
        "partials: fs = {:.6} 1/s^2, fdv = {:.6} 1/s, fv = {:.6} 1/s\n",
        p.fs, p.fdv, p.fv
    );
    s += &format!(
        "string stability fv^2/2 - fdv fv - fs = {:.6} ({})\n",
        r.string_stability,
        if r.string_stability >= 0.0 {
            "string stable"
        } else {
            "string unstable"
        }
    );
    let top = r.most_unstable;
    s += &format!(
        "ring: {} (largest growth rate {:.6} 1/s, mode {})\n",
        if r.unstable { "UNSTABLE" } else { "stable" },
        top.lambda.re,
        top.mode
    );
    match (r.period_s, r.wave_speed_mps) {
        (Some(period), Some(c)) => {
            s += &format!(
            "most unstable mode: period {period:.3} s, wave speed {c:.3} m/s ({:.1} km/h, {})\n",
            c * 3.6,
            if c < 0.0 { "upstream" } else { "downstream" }
        )
        }
        (Some(period), None) => s += &format!("most unstable mode: period {period:.3} s\n"),
        _ => s += "most unstable mode: does not oscillate\n",
    }
    match r.unstable_density_range_veh_per_km {
        Some((lo, hi)) => {
            let (lo_open, hi_open) = r.unstable_density_range_at_scan_limit;
            let mark = |open: bool, what: &str| {
                if open {
                    format!(" (or {what}: the scan's limit)")
                } else {
                    String::new()
                }
            };
            s += &format!(
                "unstable densities with {} vehicles: {lo:.2}{} to {hi:.2}{} veh/km\n",
                r.ring.vehicles,
                mark(lo_open, "lower"),
                mark(hi_open, "higher"),
            )
        }
        None => {
            s += &format!(
                "unstable densities with {} vehicles: none\n",
                r.ring.vehicles
            )
        }
    }
    s
}
