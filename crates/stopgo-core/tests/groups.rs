//! Vehicle groups: many AVs declared without listing each, addressed by events.

use stopgo_core::scenario::Scenario;
use stopgo_core::vehicle::Role;
use stopgo_core::Sim;

fn ring(n: usize, groups: &str, events: &str) -> Result<Scenario, stopgo_core::StopgoError> {
    let text = format!(
        "name = \"g\"\nduration_s = 20.0\n[road]\nkind = \"ring\"\nlength_m = {}\n[vehicles]\ncount = {n}\nlength_m = 4.5\n{groups}\n{events}",
        n as f64 * 260.0 / 22.0
    );
    Scenario::from_toml_str(&text, "g.toml")
}

const FS_EVENT: &str =
    "[[events]]\nt_s = 5.0\ngroup = \"avs\"\ncontroller = { kind = \"follower-stopper\" }\nu_mps = 6.0\n";

#[test]
fn every_kth_vehicle_and_first() {
    let sc = ring(66, "[[groups]]\nname = \"avs\"\nevery = 22\n", FS_EVENT).unwrap();
    assert_eq!(sc.group_members("avs"), vec![22, 44, 66]);
    assert_eq!(sc.av_ids(), vec![22, 44, 66]);
    let sc = ring(
        66,
        "[[groups]]\nname = \"avs\"\nevery = 22\nfirst = 1\n",
        FS_EVENT,
    )
    .unwrap();
    assert_eq!(sc.group_members("avs"), vec![1, 23, 45]);
}

#[test]
fn share_even_and_random() {
    let sc = ring(
        100,
        "[[groups]]\nname = \"avs\"\nshare = 0.05\nplacement = \"even\"\n",
        FS_EVENT,
    )
    .unwrap();
    assert_eq!(sc.group_members("avs"), vec![20, 40, 60, 80, 100]);
    let mut sc = ring(
        100,
        "[[groups]]\nname = \"avs\"\nshare = 0.05\nplacement = \"random\"\n",
        FS_EVENT,
    )
    .unwrap();
    let a = sc.group_members("avs");
    assert_eq!(a.len(), 5);
    assert!(a.windows(2).all(|w| w[0] < w[1]) && a.iter().all(|&i| (1..=100).contains(&i)));
    assert_eq!(
        a,
        sc.group_members("avs"),
        "seeded: the same draw each time"
    );
    sc.seed = 2;
    assert_ne!(a, sc.group_members("avs"), "another seed, another draw");
}

#[test]
fn a_group_event_automates_every_member() {
    let sc = ring(
        44,
        "[[groups]]\nname = \"avs\"\nids = [3, 30]\n",
        &format!("{FS_EVENT}[[events]]\nt_s = 12.0\ngroup = \"avs\"\nu_mps = 4.0\n"),
    )
    .unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let roles: Vec<usize> = (0..44).filter(|&i| sim.roles()[i] == Role::Av).collect();
    assert_eq!(roles, vec![2, 29]);
    while sim.time_s() < 6.0 {
        sim.step(&mut []).unwrap();
    }
    for id in [3, 30] {
        assert_eq!(sim.controller_of(id), "follower-stopper");
        assert_eq!(sim.set_point(id), Some(6.0));
    }
    assert_eq!(sim.controller_of(4), "human");
    while sim.time_s() < 13.0 {
        sim.step(&mut []).unwrap();
    }
    assert_eq!(sim.set_point(3), Some(4.0));
    assert_eq!(sim.set_point(30), Some(4.0));
}

#[test]
fn bad_groups_are_refused_naming_the_field() {
    let cases = [
        ("[[groups]]\nname = \"avs\"\n", FS_EVENT, "groups[0].every"),
        (
            "[[groups]]\nname = \"avs\"\nevery = 2\nshare = 0.1\n",
            FS_EVENT,
            "groups[0].every",
        ),
        (
            "[[groups]]\nname = \"avs\"\nevery = 0\n",
            FS_EVENT,
            "groups[0].every",
        ),
        (
            "[[groups]]\nname = \"avs\"\nshare = 1.5\n",
            FS_EVENT,
            "groups[0].share",
        ),
        (
            "[[groups]]\nname = \"avs\"\nids = [0]\n",
            FS_EVENT,
            "groups[0].ids",
        ),
        (
            "[[groups]]\nname = \"avs\"\nids = [1]\n[[groups]]\nname = \"avs\"\nids = [2]\n",
            FS_EVENT,
            "groups[1].name",
        ),
        (
            "[[groups]]\nname = \"x\"\nids = [1]\n",
            FS_EVENT,
            "events[0].group",
        ),
        (
            "[[groups]]\nname = \"avs\"\nids = [1]\n",
            "[[events]]\nt_s = 1.0\nvehicle = 1\ngroup = \"avs\"\nu_mps = 3.0\n",
            "events[0].group",
        ),
        (
            "",
            "[[events]]\nt_s = 1.0\nu_mps = 3.0\n",
            "events[0].vehicle",
        ),
    ];
    for (groups, events, field) in cases {
        let e = ring(44, groups, events).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("g.toml"), "{field}: {e}");
    }
}

#[test]
fn ring_large_is_one_av_per_22() {
    let sc = Scenario::built_in("ring-large").unwrap();
    assert_eq!(sc.vehicles.count, 1_000_000);
    let avs = sc.av_ids();
    assert_eq!(avs.len(), 1_000_000 / 22);
    assert_eq!(&avs[..2], &[22, 44]);
    let density = sc.vehicles.count as f64 / sc.road.length_m();
    assert!((density - 22.0 / 260.0).abs() < 1e-9);
}

#[test]
fn impossible_runs_are_refused_up_front() {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    for (field, set) in [
        ("duration_s", (1e12, 0.05, 30.0)),
        ("duration_s", (600.0, 1e-9, 30.0)),
        ("output_hz", (600.0, 0.05, 1e9)),
    ] {
        (sc.duration_s, sc.step_s, sc.output_hz) = set;
        let e = sc.validate("x").unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    sc.vehicles.count = 1_000_000;
    sc.vehicles.fleet = None;
    sc.road = stopgo_core::network::Road::ring(2e7);
    (sc.duration_s, sc.step_s, sc.output_hz) = (1e7, 0.05, 1e-3);
    let e = sc.validate("x").unwrap_err().to_string();
    assert!(e.contains("step_s") && e.contains("days"), "{e}");
}

#[test]
fn an_observer_joining_mid_run_gets_the_frames_from_then_on() {
    use stopgo_core::observe::{FnObserver, Frame};
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 2.0;
    let mut sim = Sim::new(&sc).unwrap();
    for _ in 0..10 {
        sim.step(&mut []).unwrap(); // 0.5 s unwatched
    }
    let mut seen: Vec<(u64, f64, f64)> = Vec::new();
    {
        let mut obs = FnObserver(|f: &Frame| {
            seen.push((f.index, f.t_s, f.distance_m[0]));
            Ok(())
        });
        sim.step(&mut [&mut obs]).unwrap();
    }
    // The step from 0.50 to 0.55 s holds the ticks at 15/30 and 16/30 s, nothing older.
    assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), vec![15, 16]);
    assert!((seen[0].1 - 0.5).abs() < 1e-12);
    assert!(seen[1].2 > seen[0].2, "frames advance along the trajectory");
}

#[test]
fn events_and_intervals_that_could_do_nothing_are_refused() {
    // A set point for a vehicle that is never put under a controller.
    let e = ring(44, "", "[[events]]\nt_s = 1.0\nvehicle = 5\nu_mps = 9.0\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("events[0].vehicle") && e.contains("never"),
        "{e}"
    );
    // human = true for a group nobody automates.
    let e = ring(
        44,
        "[[groups]]\nname = \"avs\"\nids = [3]\n",
        "[[events]]\nt_s = 1.0\ngroup = \"avs\"\nhuman = true\n",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("events[0].group"), "{e}");
    // A set point before the controller event is fine (U given ahead of activation).
    ring(
        44,
        "",
        "[[events]]\nt_s = 1.0\nvehicle = 5\nu_mps = 6.0\n[[events]]\nt_s = 2.0\nvehicle = 5\ncontroller = { kind = \"follower-stopper\" }\n",
    )
    .unwrap();
    // Intervals out of order or with an empty label.
    let e = ring(
        44,
        "[[intervals]]\nlabel = \"A\"\nstart_s = 10.0\n[[intervals]]\nlabel = \"B\"\nstart_s = 5.0\n",
        "",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("intervals[1].start_s") && e.contains("g.toml"),
        "{e}"
    );
    let e = ring(44, "[[intervals]]\nlabel = \" \"\nstart_s = 0.0\n", "")
        .unwrap_err()
        .to_string();
    assert!(e.contains("intervals[0].label"), "{e}");
    // placement goes with share only; an unknown group says there are none.
    let e = ring(
        44,
        "[[groups]]\nname = \"avs\"\nevery = 4\nplacement = \"random\"\n",
        FS_EVENT,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("groups[0].placement"), "{e}");
    let e = ring(44, "", FS_EVENT).unwrap_err().to_string();
    assert!(e.contains("defines no [[groups]]"), "{e}");
}

#[test]
fn two_random_groups_draw_independently() {
    let sc = ring(
        100,
        "[[groups]]\nname = \"a\"\nshare = 0.2\nplacement = \"random\"\n[[groups]]\nname = \"b\"\nshare = 0.2\nplacement = \"random\"\n",
        "",
    )
    .unwrap();
    assert_ne!(sc.group_members("a"), sc.group_members("b"));
}
