use super::*;

fn spec(text: &str) -> Result<Sweep> {
    Sweep::from_toml_str(text, "s.toml", None)
}

fn err(text: &str) -> String {
    spec(text).unwrap_err().to_string()
}

const BASE: &str = "scenario = \"ring-human-22\"\nseeds = [1, 2]\n[set]\nduration_s = 20.0\n";

#[test]
fn every_built_in_survives_the_trip_through_toml() {
    for b in crate::scenario::BUILT_INS {
        let sc = Scenario::built_in(b.name).unwrap();
        let v = Value::try_from(&sc).unwrap();
        assert_eq!(to_scenario(&v, b.name, &[]).unwrap(), sc, "{}", b.name);
    }
}

#[test]
fn a_grid_runs_point_major_with_the_first_key_slowest() {
    let s = spec(&format!(
        "{BASE}[grid]\n\"human.model.vm_mps\" = [9.0, 10.5]\n\"vehicles.count\" = {{ start = 20, stop = 22, step = 2 }}\n"
    ))
    .unwrap();
    assert_eq!(s.runs(), 8);
    assert_eq!(s.params[0].kind, ParamKind::Float);
    assert_eq!(s.params[1].kind, ParamKind::Integer);
    assert_eq!(s.point_and_seed(3), (1, 2));
    let sc = s.scenario(3).unwrap();
    assert_eq!((sc.seed, sc.vehicles.count, sc.duration_s), (2, 22, 20.0));
    let sc = s.scenario(4).unwrap();
    assert_eq!(sc.vehicles.count, 20);
    assert_eq!(
        s.cells(2),
        vec![ParamValue::Float(10.5), ParamValue::Integer(20)]
    );
    assert_eq!(
        s.describe_point(1),
        "human.model.vm_mps = 9.0, vehicles.count = 22"
    );
    assert!(s.scenario(8).unwrap_err().to_string().contains("no run 8"));
}

#[test]
fn zipped_keys_move_together_after_the_grid() {
    let s = spec(&format!(
        "{BASE}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.2]\n[zip]\n\"vehicles.count\" = [20, 22]\n\"road.length_m\" = [236.4, 260.0]\n"
    ))
    .unwrap();
    assert_eq!(s.points.len(), 4);
    let sc = s.point_scenario(1).unwrap();
    assert_eq!((sc.vehicles.count, sc.road.length_m()), (22, 260.0));
    assert_eq!(s.params.len(), 3);
    let e = err(&format!(
        "{BASE}[zip]\n\"vehicles.count\" = [20, 22]\n\"road.length_m\" = [260.0]\n"
    ));
    assert!(e.contains("one length"), "{e}");
}

#[test]
fn no_swept_parameter_is_one_point() {
    let s = spec(BASE).unwrap();
    assert_eq!((s.points.len(), s.runs()), (1, 2));
    assert_eq!(s.scenario(1).unwrap().seed, 2);
    let s = spec("scenario = \"ring-human-22\"\nseeds = { first = 5, count = 3 }\n").unwrap();
    assert_eq!(s.seeds, vec![5, 6, 7]);
}

#[test]
fn bad_specs_name_the_spec_and_the_parameter_before_running() {
    let cases: &[(&str, &[&str])] = &[
        (
            "[grid]\n\"human.model.vmax\" = [1.0]\n",
            &["s.toml", "human.model.vmax", "unknown field"],
        ),
        (
            "[grid]\n\"human.modell.vm_mps\" = [1.0]\n",
            &["s.toml", "human.modell.vm_mps", "no `human.modell`"],
        ),
        (
            "[grid]\n\"human.model.vm_mps\" = [\"fast\"]\n",
            &["s.toml", "human.model.vm_mps", "invalid type"],
        ),
        (
            "[grid]\n\"human.model.vm_mps\" = [10.0, -1.0]\n",
            &["s.toml", "point 2", "human.model.vm_mps", "positive"],
        ),
        (
            "[grid]\n\"events.3.u_mps\" = [1.0]\n",
            &["s.toml", "events.3.u_mps"],
        ),
        (
            "[grid]\n\"vehicles.count\" = []\n",
            &["s.toml", "vehicles.count", "empty"],
        ),
        ("[grid]\nseed = [1]\n", &["s.toml", "seed", "seeds"]),
        (
            "[grid]\n\"human.model\" = [1]\n\"human.model.vm_mps\" = [1.0]\n",
            &["overlaps"],
        ),
        (
            "[zip]\n\"duration_s\" = [1.0]\n",
            &["duration_s", "overlaps"],
        ),
        ("[grid]\n\"x\" = 3\n", &["s.toml", "`x`", "list of values"]),
        ("[bogus]\n", &["s.toml", "unknown key `bogus`"]),
        ("[grid]\n\"duration_\" = [1.0]\n", &["duration_"]),
    ];
    for (extra, needles) in cases {
        let e = err(&format!("{BASE}{extra}"));
        for n in *needles {
            assert!(e.contains(n), "`{extra}`: `{n}` not in: {e}");
        }
        assert!(!e.contains('\n'), "one line: {e}");
    }
    for (text, needle) in [
        ("seeds = [1]\n", "`scenario` is missing"),
        ("scenario = \"nope\"\nseeds = [1]\n", "unknown scenario"),
        ("scenario = \"ring-human-22\"\n", "`seeds`: missing"),
        ("scenario = \"ring-human-22\"\nseeds = []\n", "no seed"),
        ("scenario = \"ring-human-22\"\nseeds = [1, 1]\n", "twice"),
        (
            "scenario = \"ring-human-22\"\nseeds = [-1]\n",
            "whole number",
        ),
        (
            "scenario = \"ring-human-22\"\nseeds = { first = 1 }\n",
            "needs `count`",
        ),
        ("scenario = 3\nseeds = [1]\n", "`scenario` must be"),
        (
            "scenario = \"ring-human-22\nseeds = [1]\n",
            "s.toml: line 1",
        ),
        (
            "scenario = \"ring-human-22\"\nseeds = [1]\n[set]\n\"vehicles.count\" = 0\n",
            "set: parameter `vehicles.count`",
        ),
    ] {
        let e = err(text);
        assert!(e.contains(needle), "`{text}`: `{needle}` not in: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
    let e = err(&format!("labels = 3\n{BASE}"));
    assert!(e.contains("`labels` must be a table"), "{e}");
}

#[test]
fn a_scenario_file_is_found_beside_the_spec() {
    let d = tempfile::tempdir().unwrap();
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.name = "mine".into();
    std::fs::write(d.path().join("mine.toml"), sc.to_toml()).unwrap();
    let f = d.path().join("spec.toml");
    std::fs::write(&f, "scenario = \"mine.toml\"\nseeds = [1]\n").unwrap();
    assert_eq!(Sweep::load(&f).unwrap().base.name, "mine");
    let e = Sweep::load(d.path()).unwrap_err().to_string();
    assert!(e.contains("folder"), "{e}");
}

#[test]
fn a_run_is_its_seed_run_of_its_point() {
    let s = spec(&format!(
        "{BASE}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.3]\n"
    ))
    .unwrap();
    let r = s.run(3).unwrap();
    assert_eq!((r.run, r.seed), (3, 2));
    let sc = s.scenario(3).unwrap();
    let direct = crate::study::run_seed(&sc, 2, &AnalyzeOptions::default()).unwrap();
    assert_eq!(r.intervals, direct.analysis.intervals);
    assert_eq!(r.onset_s, direct.analysis.onset_s);
    assert_ne!(s.run(1).unwrap().intervals, r.intervals);
}

#[test]
fn the_fingerprint_follows_what_decides_the_rows() {
    let a = spec(&format!(
        "{BASE}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.3]\n"
    ))
    .unwrap();
    let b = spec(&format!(
        "{BASE}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.3]\n"
    ))
    .unwrap();
    let c = spec(&format!(
        "{BASE}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.4]\n"
    ))
    .unwrap();
    assert_eq!(a.fingerprint(), b.fingerprint());
    assert_ne!(a.fingerprint(), c.fingerprint());
}

#[test]
fn shards_split_the_runs_round_robin() {
    let s: Shard = "2/3".parse().unwrap();
    assert_eq!((s.index, s.count), (2, 3));
    assert!(s.has(1) && s.has(4) && !s.has(0));
    for bad in ["0/3", "4/3", "1", "a/b", "1/0", ""] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
    let sw = spec(&format!(
        "{BASE}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.2, 0.3]\n"
    ))
    .unwrap();
    let mut all: Vec<u64> = (1..=4)
        .flat_map(|i| sw.shard_runs(Shard { index: i, count: 4 }))
        .collect();
    all.sort();
    assert_eq!(all, (0..6).collect::<Vec<_>>());
}

#[test]
fn paths_override_one_scenario_and_name_the_path() {
    let sc = Scenario::built_in("experiment-a").unwrap();
    let o = with_paths(
        &sc,
        &[
            ("events.0.u_mps".into(), Value::Float(7.25)),
            ("seed".into(), Value::Integer(9)),
        ],
        "py",
    )
    .unwrap();
    assert_eq!((o.events[0].u_mps, o.seed), (Some(7.25), 9));
    let e = with_paths(&sc, &[("events.0.u_mps".into(), Value::Float(-1.0))], "py")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("py: parameter `events.0.u_mps`"), "{e}");
    let e = with_paths(&sc, &[("nope.x".into(), Value::Float(1.0))], "py")
        .unwrap_err()
        .to_string();
    assert!(e.contains("`nope.x`") && e.contains("no `nope`"), "{e}");
    let v = Value::try_from(&sc).unwrap();
    assert_eq!(scenario_from_value(&v, "d").unwrap(), sc);
    let e = scenario_from_value(&Value::Integer(1), "d")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("d: "), "{e}");
}

#[test]
fn labels_and_derived_axes_are_read_and_checked_at_load() {
    let d = tempfile::tempdir().unwrap();
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.groups
        .push(toml::from_str("name = \"avs\"\nevery = 11").unwrap());
    std::fs::write(d.path().join("avs.toml"), sc.to_toml()).unwrap();
    let load = |text: &str| Sweep::from_toml_str(text, "s.toml", Some(d.path()));
    let base = "scenario = \"avs.toml\"\nseeds = [1, 2]\n[set]\nduration_s = 20.0\n";
    let zip = "[zip]\n\"groups.0.every\" = [11, 22]\n\"human.model.vm_mps\" = [9.0, 10.5]\n";
    let s = load(&format!(
        "{base}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.3]\n{zip}\
         [labels]\n\"groups.0.every\" = \"Vehicles per AV\"\nvelocity_std_mps = \"Std (m/s)\"\n\
         [axes.av_share]\nexpr = \"100 * groups.avs.size / vehicles.count\"\nlabel = \"AV share (%)\"\n"
    ))
    .unwrap();
    assert_eq!(s.zipped, 2);
    assert_eq!(s.blocks(), [vec![0], vec![1, 2]]);
    assert_eq!(s.label("groups.0.every"), Some("Vehicles per AV"));
    assert_eq!(s.label("velocity_std_mps"), Some("Std (m/s)"));
    assert_eq!(s.label("av_share"), Some("AV share (%)"));
    assert_eq!(s.label("human.model.vm_mps"), None);
    // 2 sigmas × 2 zip points: 2 AVs among 22 (every 11), then 1 (every 22).
    assert_eq!(s.axes.len(), 1);
    let want = [200.0 / 22.0, 100.0 / 22.0, 200.0 / 22.0, 100.0 / 22.0];
    assert_eq!(s.axes[0].values.len(), 4);
    for (x, w) in s.axes[0].values.iter().zip(want) {
        assert!((x - w).abs() < 1e-12, "{x} {w}");
    }
    // Labels and axes never change the rows, so not the fingerprint.
    let plain = load(&format!(
        "{base}[grid]\n\"noise.sigma_mps2\" = [0.1, 0.3]\n{zip}"
    ))
    .unwrap();
    assert_eq!(s.fingerprint(), plain.fingerprint());
    let plan = s.plan_lines().join("\n");
    assert!(
        plan.contains("axis:      av_share = 100 * groups.avs.size / vehicles.count (AV share (%)): 9.0909, 4.5455, 9.0909, 4.5455"),
        "{plan}"
    );
    assert_eq!(plain.blocks(), [vec![0], vec![1, 2]]);
}

#[test]
fn bad_labels_and_axes_are_one_line_naming_the_field() {
    let grid = "[grid]\n\"human.model.vm_mps\" = [9.0, 10.5]\n";
    for (extra, want) in [
        (
            "[labels]\n\"vehicles.cont\" = \"N\"\n",
            "s.toml: labels: `vehicles.cont` is not a swept parameter, a metric column or an `[axes]` name",
        ),
        ("[labels]\n\"human.model.vm_mps\" = \"\"\n", "s.toml: labels: `human.model.vm_mps` must be a non-empty string"),
        ("[axes.n]\nexpr = \"vehicles.count *\"\n", "s.toml: axes: `n`.expr `vehicles.count *`: expected a number"),
        (
            "[axes.n]\nexpr = \"1 / (human.model.vm_mps - 9)\"\n",
            "s.toml: axes: `n` at point 1 (human.model.vm_mps = 9.0): division of 1 by zero",
        ),
        (
            "[axes.n]\nexpr = \"groups.avs.size\"\n",
            "s.toml: axes: `n` at point 1 (human.model.vm_mps = 9.0): `groups.avs.size`: no group named `avs`",
        ),
        ("[axes.\"human.model.vm_mps\"]\nexpr = \"1\"\n", "already a parameter or metric column"),
    ] {
        let e = err(&format!("{BASE}{grid}{extra}"));
        assert!(e.contains(want), "{extra}: {e}");
        assert!(!e.contains('\n'), "one line: {e}");
    }
    let e = err(&format!("labels = 3\n{BASE}"));
    assert!(e.contains("`labels` must be a table"), "{e}");
}
