//! A mutation fuzzer of the project's own over every loader the CLI uses: recordings (all
//! formats, through the reader and the human side), URDFs (through the loader, the collision
//! model and the consistency check) and robot TOMLs. The seeds are the bundled files and, when
//! present, the real ones in `../shared/data`; mutations cut, duplicate and insert text and swap
//! number tokens for hostile values (NaN, ±inf, 1e308, 2³², 2⁶⁴−1, 0, −1). Each input must end in
//! a clean error or in finite output — never a panic — and the whole harness in bounded time: a
//! watchdog aborts the process (a failed test, not a hung CI) if it runs past its limit.
//! proptest keeps the inputs of every failure in `tests/fuzz.proptest-regressions`; the
//! reproducers of issue 11 are in `tests/malformed.rs`.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Once;
use std::time::Duration;

use bimanual::pipeline::{human, HumanSettings, Job, LinkLengths};
use bimanual::robot::{check_model, CollisionModel, DualArm, RobotConfig, RobotModel};
use bimanual::skeleton::{read_recording_text, Recording};
use proptest::prelude::*;

/// Aborts the test process if the harness runs longer than this: a hang must fail, not stall CI.
const WATCHDOG: Duration = Duration::from_secs(240);

/// The watchdog's limit: [`WATCHDOG`] times `FUZZ_SCALE`.
fn watchdog_limit() -> Duration {
    WATCHDOG * cases(1)
}

fn watchdog() {
    static START: Once = Once::new();
    START.call_once(|| {
        std::thread::spawn(|| {
            let limit = watchdog_limit();
            std::thread::sleep(limit);
            eprintln!("fuzz: the harness ran past {limit:?}: something hangs");
            std::process::abort();
        });
    });
}

/// `n` cases, times `FUZZ_SCALE` when set (a longer run by hand: `FUZZ_SCALE=50 cargo test
/// --test fuzz`); CI runs the plain counts in seconds.
fn cases(n: u32) -> u32 {
    let scale = std::env::var("FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse::<u32>().ok());
    n.saturating_mul(scale.unwrap_or(1).max(1))
}

/// Values that have broken parsers and numerics before.
const HOSTILE: [&str; 12] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e400",
    "4294967296",
    "18446744073709551615",
    "0",
    "-1",
    "1e200",
];

#[derive(Debug, Clone)]
enum Mutation {
    /// Cut `len` bytes at a relative position.
    Cut(f64, usize),
    /// Duplicate the line at a relative position.
    DuplicateLine(f64),
    /// Insert text at a relative position.
    Insert(f64, String),
    /// Replace the number token nearest a relative position by a hostile value.
    Hostile(f64, usize),
    /// Multiply the number token nearest a relative position by a finite factor.
    Perturb(f64, f64),
}

/// Finite perturbations: a reader accepts them, the numerics behind it must cope.
fn gentle() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        1 => (0.0..1.0).prop_map(Mutation::DuplicateLine),
        6 => (0.0..1.0, prop::sample::select(vec![0.0, -1.0, 1.5, 10.0, 1e3, 1e-3])).prop_map(|(p, f)| Mutation::Perturb(p, f)),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0.0..1.0, 1usize..64).prop_map(|(p, n)| Mutation::Cut(p, n)),
        (0.0..1.0).prop_map(Mutation::DuplicateLine),
        (0.0..1.0, "[ -~\n]{0,12}").prop_map(|(p, s)| Mutation::Insert(p, s)),
        (0.0..1.0, 0usize..HOSTILE.len()).prop_map(|(p, i)| Mutation::Hostile(p, i)),
        (0.0..1.0, 0usize..HOSTILE.len()).prop_map(|(p, i)| Mutation::Hostile(p, i)),
    ]
}

/// The char boundary at or before a relative position.
fn at(text: &str, p: f64) -> usize {
    let mut i = ((text.len() as f64) * p) as usize;
    i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn apply(text: &str, muts: &[Mutation]) -> String {
    let mut s = text.to_string();
    for m in muts {
        match m {
            Mutation::Cut(p, n) => {
                let a = at(&s, *p);
                let mut b = (a + n).min(s.len());
                while !s.is_char_boundary(b) {
                    b -= 1;
                }
                s.replace_range(a..b, "");
            }
            Mutation::DuplicateLine(p) => {
                let a = at(&s, *p);
                let start = s[..a].rfind('\n').map_or(0, |i| i + 1);
                let end = s[a..].find('\n').map_or(s.len(), |i| a + i + 1);
                let line = s[start..end].to_string();
                s.insert_str(end, &line);
            }
            Mutation::Insert(p, t) => {
                let a = at(&s, *p);
                s.insert_str(a, t);
            }
            Mutation::Hostile(p, _) | Mutation::Perturb(p, _) => {
                let a = at(&s, *p);
                // The number token that starts at or after a.
                let bytes = s.as_bytes();
                let Some(start) = (a..s.len()).find(|&k| bytes[k].is_ascii_digit()) else {
                    continue;
                };
                let end = (start..s.len())
                    .find(|&k| !(bytes[k].is_ascii_digit() || bytes[k] == b'.' || bytes[k] == b'e'))
                    .unwrap_or(s.len());
                let value = match m {
                    Mutation::Hostile(_, i) => HOSTILE[*i].to_string(),
                    // Coordinates, not counts: only tokens with a decimal point.
                    Mutation::Perturb(_, f) if s[start..end].contains('.') => {
                        match s[start..end].parse::<f64>() {
                            Ok(v) => format!("{:?}", v * f),
                            Err(_) => continue,
                        }
                    }
                    Mutation::Perturb(..) => continue,
                    _ => unreachable!(),
                };
                s.replace_range(start..end, &value);
            }
        }
    }
    s
}

/// Seeds: (name, text). Large real files are cut to their first 20 kB (a reader must cope with
/// a truncated file too) to keep each case fast.
fn seeds(paths: &[PathBuf]) -> Vec<(PathBuf, String)> {
    paths
        .iter()
        .filter_map(|p| {
            let text = std::fs::read_to_string(p).ok()?;
            let cut = at(&text, (20_000.0 / text.len().max(1) as f64).min(1.0));
            Some((p.clone(), text[..cut].to_string()))
        })
        .collect()
}

fn recording_seeds() -> Vec<(PathBuf, String)> {
    seeds(&recording_paths())
}

/// Whole recordings, for the human side (a prefix is too short to correct).
fn whole_recordings() -> Vec<(PathBuf, String)> {
    recording_paths()
        .iter()
        .filter_map(|p| Some((p.clone(), std::fs::read_to_string(p).ok()?)))
        .collect()
}

fn recording_paths() -> Vec<PathBuf> {
    let mut paths = vec![common::root().join("examples/data/synthetic_box_lift_01.skeleton")];
    if let Some(k) = common::shared_data("kinect") {
        for rel in [
            "msrc12_kinect1/P1_1_1_p19.csv",
            "ntu_rgbd_kinect2/S001C001P001R001A001.skeleton",
            "pku_mmd_kinect2/A10N08-L.txt",
            "msr_daily_activity3d_kinect1/a03_s01_e01_skeleton.txt",
        ] {
            paths.push(k.join(rel));
        }
    }
    paths
}

fn urdf_seeds() -> Vec<(PathBuf, String)> {
    let mut paths = vec![
        common::root().join("robots/dual_anthro.urdf"),
        common::root().join("robots/dual_panda.urdf"),
    ];
    if let Some(u) = common::shared_data("urdf/urdf_yumi/yumi.urdf") {
        paths.push(u);
    }
    // Whole files: a cut URDF is mostly malformed XML, which tests little beyond the parser.
    paths
        .iter()
        .filter_map(|p| Some((p.clone(), std::fs::read_to_string(p).ok()?)))
        .collect()
}

/// A recording that was read must hold finite positions and time stamps.
fn assert_finite(r: &Recording) {
    assert!(r.times.iter().all(|t| t.is_finite()));
    for f in &r.frames {
        for j in f.joints.iter().flatten() {
            assert!(j.position.iter().all(|v| v.is_finite()), "{:?}", j.position);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(300), ..ProptestConfig::default() })]

    #[test]
    fn mutated_recordings_are_read_or_refused(which in 0usize..16, muts in prop::collection::vec(mutation(), 1..6)) {
        watchdog();
        let seeds = recording_seeds();
        let (path, text) = &seeds[which % seeds.len()];
        let mutated = apply(text, &muts);
        if let Ok(r) = read_recording_text(&mutated, path, None, None) {
            assert_finite(&r);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(150), ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdfs_load_and_check_or_are_refused(which in 0usize..16, muts in prop::collection::vec(mutation(), 1..4)) {
        watchdog();
        let seeds = urdf_seeds();
        let (path, text) = &seeds[which % seeds.len()];
        let mutated = apply(text, &muts);
        if let Ok(model) = RobotModel::from_str_at(&mutated, path) {
            let _ = CollisionModel::for_model(&model, |_| 0.0);
            if let Ok(report) = check_model(&model, 3, 1) {
                // A NaN must not vanish into "consistent".
                for c in &report.chains {
                    prop_assert!(!c.jacobian_max_error.is_nan() || !report.ok, "{}: NaN Jacobian error reported consistent", c.name);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(150), ..ProptestConfig::default() })]

    #[test]
    fn mutated_robot_tomls_load_or_are_refused(panda in any::<bool>(), muts in prop::collection::vec(mutation(), 1..4)) {
        watchdog();
        let name = if panda { "dual_panda" } else { "dual_anthro" };
        let dir = common::root().join("robots");
        let text = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        let mutated = apply(&text, &muts);
        let path: &Path = &dir.join(format!("{name}.toml"));
        if let Ok(config) = RobotConfig::from_str_at(&mutated, path) {
            if let Ok(model) = RobotModel::from_file(&config.urdf) {
                let _ = DualArm::new(model, config, path);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(48), ..ProptestConfig::default() })]

    #[test]
    fn mutated_recordings_through_the_human_side(which in 0usize..16, muts in prop::collection::vec(gentle(), 1..8)) {
        watchdog();
        let seeds = whole_recordings();
        let (path, text) = &seeds[which % seeds.len()];
        let mutated = apply(text, &muts);
        let rec = read_recording_text(&mutated, path, None, None);
        let Ok(rec) = rec else { return Ok(()); };
        let job = Job {
            recordings: vec![rec],
            human: HumanSettings { box_width: None, links: LinkLengths::Auto, ..HumanSettings::default() },
            ..Job::default()
        };
        if let Ok(h) = human(&job, &mut |_| {}) {
            for (_, _, t) in h.corrected.corrected.points() {
                prop_assert!(t.positions.iter().all(|v| v.is_finite()));
            }
        }
    }
}

/// A joint map of `bimanual fk` for YuMi's left arm with a mimic gripper (the bundled Panda has
/// none): every value kind the reader must handle, as the seed the mutations start from.
const FK_SEED: &str = r#"[{"yumi_joint_1_l": 0.1, "yumi_joint_2_l": -0.5, "yumi_joint_7_l": 1.2},
{"yumi_joint_3_l": 0.3, "yumi_joint_4_l": -1e-3, "yumi_joint_5_l": 2, "yumi_joint_6_l": 0},
{"gripper_l_joint": 0.01, "gripper_l_joint_m": 0.01}, {"gripper_l_joint": 0.02}, {}]"#;

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(300), ..ProptestConfig::default() })]

    #[test]
    fn mutated_fk_joint_maps_are_evaluated_or_refused(muts in prop::collection::vec(mutation(), 1..5)) {
        watchdog();
        // YuMi when the shared data is there (a mimic finger joint), else the bundled Panda pair
        // (its joint names then make most maps unknown-joint errors, still a clean refusal).
        static ROBOT: std::sync::OnceLock<(RobotModel, bimanual::robot::KinematicChain)> = std::sync::OnceLock::new();
        let (model, chain) = ROBOT.get_or_init(|| {
            let (urdf, tip) = match common::shared_data("urdf/urdf_yumi/yumi.urdf") {
                Some(u) => (u, "gripper_l_finger_l"),
                None => (common::root().join("robots").join("dual_panda.urdf"), "left_hand"),
            };
            let model = RobotModel::from_file(&urdf).unwrap();
            let root = model.links[model.root].name.clone();
            let chain = bimanual::robot::KinematicChain::new(&model, &root, tip, |_| 0.0).unwrap();
            (model, chain)
        });
        let mut state = chain.state();
        let mutated = apply(FK_SEED, &muts);
        if let Ok(maps) = bimanual::robot::parse_joint_maps(&mutated) {
            for (n, map) in maps.iter().enumerate() {
                if let Ok(q) = bimanual::robot::joint_vector(model, chain, n, map) {
                    prop_assert!(q.iter().all(|v| v.is_finite()), "{q:?}");
                    chain.forward_with_jacobian(&q, &mut state).unwrap();
                    prop_assert!(state.tip_position().iter().all(|v| v.is_finite()));
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(300), ..ProptestConfig::default() })]

    #[test]
    fn mutated_skill_files_are_read_or_refused(muts in prop::collection::vec(mutation(), 1..5)) {
        watchdog();
        // The bundled demonstrations' skill, as `bimanual learn` writes it, mutated: it reads
        // back (and then rolls out to finite values) or is refused with an error, never a panic.
        static SKILL: std::sync::OnceLock<String> = std::sync::OnceLock::new();
        let text = SKILL.get_or_init(|| {
            let h = bimanual::pipeline::human(&bimanual::pipeline::Job::default(), &mut |_| {}).unwrap();
            bimanual::skill::Skill::learn(&h.demonstrations, &h.corrected.settings, Vec::new())
                .unwrap()
                .to_json()
                .unwrap()
        });
        let mutated = apply(text, &muts);
        if let Ok(skill) = bimanual::skill::Skill::from_json(&mutated) {
            let d = skill.demonstrated;
            if let Ok(path) = skill.rollout(d.start, d.goal, None, 0.01) {
                prop_assert!(path.trajectory.positions.iter().all(|v| v.is_finite()));
            }
        }
    }
}
