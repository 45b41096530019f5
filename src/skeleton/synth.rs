//! Synthetic demonstrations of two hands lifting a box, moving it and putting it down — the
//! paper's task (Fig. 5), whose recordings are not public — written in NTU RGB+D `.skeleton`
//! format with Kinect-like errors. They are synthetic, and every file says so in a trailing
//! line after its frames (which NTU readers, which stop after the frame count, ignore).
//!
//! The subject faces the sensor 2.5 m away (camera space: x to the subject's right, y up, z
//! away from the sensor). The box, 0.33 m between the wrists, starts on a table in front,
//! is lifted 0.2 m, carried 0.12 m to the side and put down, with minimum-jerk timing between
//! key poses over about 4 s at 30 Hz. Elbows follow from the shoulders and wrists with the arm
//! lengths 0.22 / 0.28 m (elbows down and out). Errors: Gaussian noise of 4 mm on the shoulders,
//! 6 mm on the elbows and 8 mm on the wrists (wrist noise about twice the shoulder's, paper
//! Fig. 6); occlusion spikes (bursts of 3–8 frames, 4–12 cm off, half of them flagged inferred: 3–5
//! per wrist and 2–4 per elbow in each demonstration), wrist dropouts (1–4 frames not tracked) and
//! further inferred stretches while the box hides a wrist.

use std::fmt::Write as _;

use rand::{Rng, SeedableRng};
use rand_distr_free::normal;

use crate::skeleton::{ArmJoint, Frame, JointSample, Tracking};
use crate::Real;

/// Box width (m).
pub const BOX_WIDTH: Real = 0.33;
/// Upper arm (m).
pub const UPPER_ARM: Real = 0.22;
/// Forearm (m).
pub const FOREARM: Real = 0.28;

mod rand_distr_free {
    use rand::Rng;
    /// A standard normal sample (Box–Muller): `rand` alone has no normal distribution.
    pub(super) fn normal(rng: &mut impl Rng) -> f64 {
        let u1: f64 = rng.random_range(f64::EPSILON..1.0);
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

fn min_jerk(u: Real) -> Real {
    let u = u.clamp(0.0, 1.0);
    10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5)
}

fn add(a: [Real; 3], b: [Real; 3]) -> [Real; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: [Real; 3], b: [Real; 3]) -> [Real; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: [Real; 3], s: Real) -> [Real; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [Real; 3], b: [Real; 3]) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [Real; 3]) -> Real {
    dot(a, a).sqrt()
}

/// The elbow of an arm with shoulder `s` and wrist `w`: on the circle where the two link
/// spheres meet, on the side of `down_out`.
fn elbow(s: [Real; 3], w: [Real; 3], down_out: [Real; 3]) -> [Real; 3] {
    let d = sub(w, s);
    let dist = norm(d).clamp(1e-6, UPPER_ARM + FOREARM - 1e-6);
    let u = scale(d, 1.0 / norm(d).max(1e-12));
    let a = (UPPER_ARM * UPPER_ARM - FOREARM * FOREARM + dist * dist) / (2.0 * dist);
    let r = (UPPER_ARM * UPPER_ARM - a * a).max(0.0).sqrt();
    let v = sub(down_out, scale(u, dot(down_out, u)));
    let v = scale(v, 1.0 / norm(v).max(1e-12));
    add(add(s, scale(u, a)), scale(v, r))
}

/// One synthetic recording: the six arm joints per frame plus the hands, 30 Hz.
///
/// Kept whole: the draws from `rng` must happen in this order for the
/// bundled files (seed 1) to stay what `examples/data` holds, which a test checks.
pub fn box_lift(rng: &mut impl Rng) -> Vec<Frame> {
    let jit = |rng: &mut dyn rand::RngCore, s: Real| rng.random_range(-s..=s);
    // Key poses of the box centre (m), jittered per demonstration.
    let keys: Vec<[Real; 3]> = [
        [0.0, 0.1, 2.25],
        [0.0, 0.3, 2.2],
        [0.12, 0.3, 2.2],
        [0.12, 0.1, 2.25],
    ]
    .iter()
    .map(|k| {
        [
            k[0] + jit(rng, 0.02),
            k[1] + jit(rng, 0.02),
            k[2] + jit(rng, 0.02),
        ]
    })
    .collect();
    let seg_s = [1.2, 1.0, 1.2].map(|d: Real| d * (1.0 + jit(rng, 0.1)));
    let hold = 0.3;
    let total = hold + seg_s.iter().sum::<Real>() + hold;
    let n = (total * 30.0).round() as usize;
    let centre = |t: Real| {
        let mut t = t - hold;
        for (i, d) in seg_s.iter().enumerate() {
            if t <= *d {
                let u = min_jerk(t / d);
                return add(keys[i], scale(sub(keys[i + 1], keys[i]), u));
            }
            t -= d;
        }
        keys[3]
    };
    let sway = [jit(rng, 1.0), jit(rng, 1.0)];
    // Occlusion events on the wrists: (joint, first frame, length, kind).
    let mut events: Vec<(usize, usize, usize, u8)> = Vec::new();
    for elbow in [1usize, 4] {
        for _ in 0..rng.random_range(2..=4) {
            events.push((elbow, rng.random_range(0..n), rng.random_range(3..=8), 0));
            // spike
        }
    }
    for wrist in [2usize, 5] {
        for _ in 0..rng.random_range(3..=5) {
            events.push((wrist, rng.random_range(0..n), rng.random_range(3..=8), 0));
            // spike
        }
        for _ in 0..rng.random_range(1..=2) {
            events.push((wrist, rng.random_range(0..n), rng.random_range(1..=4), 1));
            // dropout
        }
        events.push((wrist, rng.random_range(0..n), rng.random_range(8..=20), 2));
        // inferred stretch
    }
    // Half the spikes are flagged inferred; the others the tracker reports as tracked.
    let spike_offset: Vec<([Real; 3], bool)> = events
        .iter()
        .map(|_| {
            let m = rng.random_range(0.04..0.12);
            let d = [normal(rng), normal(rng), normal(rng)];
            (scale(d, m / norm(d).max(1e-12)), rng.random_bool(0.5))
        })
        .collect();
    (0..n)
        .map(|k| {
            let t = k as Real / 30.0;
            let c = centre(t);
            let body = [
                0.01 * (1.3 * t + sway[0]).sin(),
                0.005 * (0.9 * t + sway[1]).sin(),
                0.0,
            ];
            let sl = add([-0.18, 0.45, 2.5], body);
            let sr = add([0.18, 0.45, 2.5], body);
            let wl = add(c, [-BOX_WIDTH / 2.0, 0.0, 0.0]);
            let wr = add(c, [BOX_WIDTH / 2.0, 0.0, 0.0]);
            let el = elbow(sl, wl, [-0.5, -1.0, 0.0]);
            let er = elbow(sr, wr, [0.5, -1.0, 0.0]);
            let hl = add(wl, [0.02, 0.0, -0.06]);
            let hr = add(wr, [-0.02, 0.0, -0.06]);
            let clean = [sl, el, wl, hl, sr, er, wr, hr];
            let sigma = [0.004, 0.006, 0.008, 0.008, 0.004, 0.006, 0.008, 0.008];
            let mut f = Frame::default();
            for (q, j) in ArmJoint::ALL.iter().enumerate() {
                let p = add(clean[q], [0, 1, 2].map(|_| sigma[q] * normal(rng)));
                f.joints[j.index()] = Some(JointSample {
                    position: p,
                    tracking: Tracking::Tracked,
                });
            }
            for (e, &(joint, start, len, kind)) in events.iter().enumerate() {
                if k < start || k >= start + len {
                    continue;
                }
                let idx = match joint {
                    1 => ArmJoint::ElbowLeft,
                    2 => ArmJoint::WristLeft,
                    4 => ArmJoint::ElbowRight,
                    _ => ArmJoint::WristRight,
                }
                .index();
                match kind {
                    0 => {
                        if let Some(s) = &mut f.joints[idx] {
                            s.position = add(s.position, spike_offset[e].0);
                            if spike_offset[e].1 {
                                s.tracking = Tracking::Inferred;
                            }
                        }
                    }
                    1 => f.joints[idx] = None,
                    _ => {
                        if let Some(s) = &mut f.joints[idx] {
                            s.tracking = Tracking::Inferred;
                        }
                    }
                }
            }
            f
        })
        .collect()
}

/// `count` recordings from `seed`.
pub fn box_lift_demos(count: usize, seed: u64) -> Vec<Vec<Frame>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count).map(|_| box_lift(&mut rng)).collect()
}

/// NTU RGB+D `.skeleton` text of frames (one body), with the non-arm joints placed plausibly
/// and a trailing line that says the data are synthetic.
pub fn to_ntu(frames: &[Frame], seed: u64, index: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", frames.len());
    let body_id = 72_057_594_037_900_000u64 + index as u64;
    for f in frames {
        let _ = writeln!(s, "1");
        let _ = writeln!(s, "{body_id} 0 1 1 1 1 0 0.01 0.02 2");
        let _ = writeln!(s, "25");
        let get = |j: ArmJoint| f.get(j).map(|x| (x.position, x.tracking));
        let mid = |a: [Real; 3], b: [Real; 3]| scale(add(a, b), 0.5);
        let (sl, sr) = (
            get(ArmJoint::ShoulderLeft).map_or([-0.18, 0.45, 2.5], |x| x.0),
            get(ArmJoint::ShoulderRight).map_or([0.18, 0.45, 2.5], |x| x.0),
        );
        let neck = add(mid(sl, sr), [0.0, 0.05, 0.0]);
        let spine_base = add(mid(sl, sr), [0.0, -0.5, 0.02]);
        let other = |j: usize| -> [Real; 3] {
            match j {
                0 => spine_base,
                1 => add(spine_base, [0.0, 0.28, 0.0]),
                2 => neck,
                3 => add(neck, [0.0, 0.15, 0.0]),
                12 | 16 => add(spine_base, [if j == 12 { -0.1 } else { 0.1 }, -0.05, 0.0]),
                13 | 17 => add(spine_base, [if j == 13 { -0.1 } else { 0.1 }, -0.45, -0.05]),
                14 | 18 => add(spine_base, [if j == 14 { -0.1 } else { 0.1 }, -0.85, 0.0]),
                15 | 19 => add(spine_base, [if j == 15 { -0.1 } else { 0.1 }, -0.9, -0.1]),
                20 => add(mid(sl, sr), [0.0, -0.02, 0.0]),
                _ => neck,
            }
        };
        let arm = [
            (4, ArmJoint::ShoulderLeft),
            (5, ArmJoint::ElbowLeft),
            (6, ArmJoint::WristLeft),
            (7, ArmJoint::HandLeft),
            (8, ArmJoint::ShoulderRight),
            (9, ArmJoint::ElbowRight),
            (10, ArmJoint::WristRight),
            (11, ArmJoint::HandRight),
        ];
        for j in 0..25 {
            let (p, state) = match arm.iter().find(|a| a.0 == j) {
                Some((_, aj)) => match get(*aj) {
                    Some((p, Tracking::Tracked)) => (p, 2),
                    Some((p, Tracking::Inferred)) => (p, 1),
                    None => ([0.0; 3], 0),
                },
                None => match j {
                    21 | 22 => (get(ArmJoint::HandLeft).map_or(other(j), |x| x.0), 2),
                    23 | 24 => (get(ArmJoint::HandRight).map_or(other(j), |x| x.0), 2),
                    _ => (other(j), 2),
                },
            };
            // Pinhole projections into the 512 × 424 depth and 1920 × 1080 colour images.
            let z = p[2].max(0.1);
            let (dx, dy) = (256.0 + 365.0 * p[0] / z, 212.0 - 365.0 * p[1] / z);
            let (cx, cy) = (960.0 + 1081.0 * p[0] / z, 540.0 - 1081.0 * p[1] / z);
            let _ = writeln!(
                s,
                "{:.7} {:.7} {:.7} {dx:.4} {dy:.4} {cx:.3} {cy:.3} 1 0 0 0 {state}",
                p[0], p[1], p[2]
            );
        }
    }
    let _ = writeln!(
        s,
        "# SYNTHETIC demonstration {index} (seed {seed}), written by `bimanual demo`: not a real Kinect recording"
    );
    s
}

/// The file name of bundled demonstration `i` (0-based), as `bimanual demo` writes it.
pub fn demo_name(i: usize) -> String {
    format!("synthetic_box_lift_{:02}.skeleton", i + 1)
}

/// Seed of the bundled demonstrations (`examples/data`).
pub const BUNDLED_SEED: u64 = 1;
/// Number of bundled demonstrations.
pub const BUNDLED_COUNT: usize = 10;

/// The bundled demonstrations (`examples/data`, seed [`BUNDLED_SEED`]: a test checks the
/// files equal this generator's output), compiled into the crate and read by the NTU reader,
/// so an installed binary needs no data files. Each is named `bundled/<file name>`.
///
/// ```
/// let recordings = bimanual::skeleton::synth::bundled_recordings()?;
/// assert_eq!(recordings.len(), 10);
/// assert!(recordings[0].len() > 100);
/// # Ok::<(), bimanual::skeleton::SkeletonError>(())
/// ```
///
/// # Errors
/// None for the files as shipped; the type is the reader's.
pub fn bundled_recordings() -> Result<Vec<crate::skeleton::Recording>, crate::skeleton::SkeletonError> {
    macro_rules! bundled {
        ($($n:literal),*) => {
            [$(include_str!(concat!("../../examples/data/synthetic_box_lift_", $n, ".skeleton"))),*]
        };
    }
    const FILES: [&str; BUNDLED_COUNT] = bundled!("01", "02", "03", "04", "05", "06", "07", "08", "09", "10");
    FILES
        .iter()
        .enumerate()
        .map(|(i, text)| {
            let name = std::path::PathBuf::from("bundled").join(demo_name(i));
            crate::skeleton::read_recording_text(text, &name, Some(crate::skeleton::Format::Ntu), None)
        })
        .collect()
}
