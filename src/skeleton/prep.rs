//! Preprocessing: gaps, confidence weights, repetitions, resampling, link lengths.
//!
//! - **Gaps**: a joint missing for at most [`PrepSettings::max_gap_s`] is filled by linear
//!   interpolation between its neighbours (weight [`PrepSettings::filled_weight`]); longer gaps
//!   are reported, and the demonstration is cut to the longest stretch without one.
//! - **Weights**: tracked 1, inferred [`PrepSettings::inferred_weight`] (kept: in NTU A001 the
//!   left wrist is inferred in 86 of 103 frames).
//! - **Repetitions** ([`segment_repetitions`]): a file holding several repetitions of a gesture
//!   (MSRC-12 holds about ten) is cut where the mean height of the wrists above the shoulders,
//!   smoothed over 9 frames, is at a local minimum between two rises above the midpoint of its
//!   range.
//! - **Resampling**: each demonstration to [`PrepSettings::samples`] points evenly spaced over its
//!   own duration (the paper uses 100 per sub-skill), which aligns them in normalised time.
//! - **Link lengths**: medians over frames where both joints are tracked.

use serde::{Deserialize, Serialize};

use crate::arms::{ArmPoint, Link, Links, Side, Skeleton};
use crate::settings::{self, InvalidSetting};
use crate::skeleton::{ArmJoint, Recording, Tracking};
use crate::Real;

/// Preprocessing settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrepSettings {
    /// Longest gap filled by interpolation (s).
    pub max_gap_s: Real,
    /// Weight of an inferred joint.
    pub inferred_weight: Real,
    /// Weight of an interpolated joint.
    pub filled_weight: Real,
    /// Samples per resampled demonstration.
    pub samples: usize,
}

impl PrepSettings {
    /// Weights in (0, 1], a gap length ≥ 0, 10 to 100,000 samples.
    ///
    /// # Errors
    /// The first value out of range.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        settings::non_negative("max_gap_s", self.max_gap_s)?;
        settings::within(
            "inferred_weight",
            self.inferred_weight,
            1e-6,
            1.0,
            "within (0, 1]",
        )?;
        settings::within("filled_weight", self.filled_weight, 1e-6, 1.0, "within (0, 1]")?;
        settings::count("samples", self.samples, 10, 100_000, "10 to 100000")
    }
}

impl Default for PrepSettings {
    fn default() -> Self {
        Self {
            max_gap_s: 0.35,
            inferred_weight: 0.3,
            filled_weight: 0.1,
            samples: 100,
        }
    }
}

/// A demonstration ready for learning: the six joints at common normalised times.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmDemo {
    /// Time stamps (s), from 0 to the demonstration's duration.
    pub times: Vec<Real>,
    /// Positions per arm point, `samples × 3`.
    pub joints: Skeleton<Vec<Real>>,
    /// Confidence weights per arm point and sample.
    pub weights: Skeleton<Vec<Real>>,
}

/// What preprocessing found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PrepReport {
    /// Gaps filled by interpolation.
    pub filled_gaps: usize,
    /// Gaps too long to fill (the demonstration was cut around them).
    pub long_gaps: usize,
    /// Frames kept out of the recording's.
    pub frames_kept: usize,
    /// Frames in the recording.
    pub frames_total: usize,
}

/// The longest stretch of a recording where all six joints are present (after filling).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stretch {
    /// Time stamps (s), from 0.
    pub times: Vec<Real>,
    /// Positions per arm point, `frames × 3`.
    pub joints: Skeleton<Vec<Real>>,
    /// Weights per arm point and frame.
    pub weights: Skeleton<Vec<Real>>,
    /// What was filled and cut.
    pub report: PrepReport,
}

/// Fills short gaps, cuts at long ones and returns the longest complete stretch.
pub fn complete_stretch(rec: &Recording, s: &PrepSettings) -> Stretch {
    let n = rec.len();
    let mut report = PrepReport {
        frames_total: n,
        ..PrepReport::default()
    };
    let mut pos: Skeleton<Vec<Option<[Real; 3]>>> = Skeleton::default();
    let mut w: Skeleton<Vec<Real>> = Skeleton::default();
    for side in Side::BOTH {
        for point in ArmPoint::ALL {
            let j = ArmJoint::of(side, point);
            let (pos, w) = (&mut pos[side][point], &mut w[side][point]);
            fill_gaps(rec, j, s, pos, w, &mut report);
        }
    }
    // The longest run of frames where all six joints are present.
    let complete: Vec<bool> = (0..n)
        .map(|i| pos.points().all(|(_, _, p)| p[i].is_some()))
        .collect();
    let (mut best, mut cur) = ((0, 0), 0);
    for i in 0..n {
        if complete[i] {
            cur += 1;
            if cur > best.1 - best.0 {
                best = (i + 1 - cur, i + 1);
            }
        } else {
            cur = 0;
        }
    }
    let (a, b) = best;
    report.frames_kept = b - a;
    let t0 = rec.times.get(a).copied().unwrap_or(0.0);
    let times = rec.times[a..b].iter().map(|t| t - t0).collect();
    let joints = Skeleton::from_points(|side, p| {
        pos[side][p][a..b]
            .iter()
            .flat_map(|p| p.unwrap_or_default())
            .collect()
    });
    let weights = Skeleton::from_points(|side, p| w[side][p][a..b].to_vec());
    Stretch {
        times,
        joints,
        weights,
        report,
    }
}

/// One joint's positions and weights over the recording, with the gaps no longer than
/// `max_gap_s` that have a sample on both sides filled by linear interpolation.
fn fill_gaps(
    rec: &Recording,
    j: ArmJoint,
    s: &PrepSettings,
    pos: &mut Vec<Option<[Real; 3]>>,
    w: &mut Vec<Real>,
    report: &mut PrepReport,
) {
    let n = rec.len();
    *pos = rec.frames.iter().map(|f| f.get(j).map(|s| s.position)).collect();
    *w = rec
        .frames
        .iter()
        .map(|f| match f.get(j).map(|s| s.tracking) {
            Some(Tracking::Tracked) => 1.0,
            Some(Tracking::Inferred) => s.inferred_weight,
            None => 0.0,
        })
        .collect();
    // Fill gaps no longer than max_gap_s that have a sample on both sides.
    let mut i = 0;
    while i < n {
        if pos[i].is_some() {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && pos[i].is_none() {
            i += 1;
        }
        let (before, after) = (start.checked_sub(1), (i < n).then_some(i));
        if let (Some(b), Some(a)) = (before, after) {
            if rec.times[a] - rec.times[b] <= s.max_gap_s + 1e-9 {
                let (pb, pa) = (pos[b].unwrap_or_default(), pos[a].unwrap_or_default());
                for m in start..i {
                    let u = (rec.times[m] - rec.times[b]) / (rec.times[a] - rec.times[b]);
                    pos[m] = Some([0, 1, 2].map(|c| pb[c] + u * (pa[c] - pb[c])));
                    w[m] = s.filled_weight;
                }
                report.filled_gaps += 1;
                continue;
            }
        }
        report.long_gaps += 1;
    }
}

/// Resamples one stretch (from [`complete_stretch`]) to `samples` points evenly spaced over
/// `[t_a, t_b]` (times relative to the stretch), by linear interpolation.
pub fn resample(
    times: &[Real],
    joints: &Skeleton<Vec<Real>>,
    weights: &Skeleton<Vec<Real>>,
    t_a: Real,
    t_b: Real,
    samples: usize,
) -> ArmDemo {
    let out_t: Vec<Real> = (0..samples)
        .map(|i| t_a + (t_b - t_a) * i as Real / (samples - 1) as Real)
        .collect();
    let mut j_out: Skeleton<Vec<Real>> = Skeleton::default();
    let mut w_out: Skeleton<Vec<Real>> = Skeleton::default();
    for &t in &out_t {
        let k = times.partition_point(|&x| x <= t).clamp(1, times.len() - 1);
        let (t0, t1) = (times[k - 1], times[k]);
        let u = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        for side in Side::BOTH {
            for p in ArmPoint::ALL {
                let (joint, weight) = (&joints[side][p], &weights[side][p]);
                for c in 0..3 {
                    let (a, b) = (joint[3 * (k - 1) + c], joint[3 * k + c]);
                    j_out[side][p].push(a + u * (b - a));
                }
                w_out[side][p].push(weight[k - 1].min(weight[k]).max(1e-3));
            }
        }
    }
    let t_first = out_t[0];
    ArmDemo {
        times: out_t.iter().map(|t| t - t_first).collect(),
        joints: j_out,
        weights: w_out,
    }
}

/// Cuts a recording's complete stretch into repetitions (see the module docs) as
/// `(start, end)` times within the stretch. One repetition when no clear rises are found.
pub fn segment_repetitions(times: &[Real], joints: &Skeleton<Vec<Real>>) -> Vec<(Real, Real)> {
    let n = times.len();
    if n < 20 {
        return vec![(times[0], times[n - 1])];
    }
    // Mean wrist height above the shoulders (camera y is up).
    let h: Vec<Real> = (0..n)
        .map(|i| {
            let (l, r) = (&joints.left, &joints.right);
            0.5 * ((l.wrist[3 * i + 1] - l.shoulder[3 * i + 1])
                + (r.wrist[3 * i + 1] - r.shoulder[3 * i + 1]))
        })
        .collect();
    let smooth: Vec<Real> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(4), (i + 5).min(n));
            h[a..b].iter().sum::<Real>() / (b - a) as Real
        })
        .collect();
    let (lo, hi) = smooth
        .iter()
        .fold((Real::INFINITY, Real::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if hi - lo < 0.1 {
        return vec![(times[0], times[n - 1])];
    }
    let mid = 0.5 * (lo + hi);
    // Rises above the midpoint.
    let mut rises = Vec::new();
    let mut above = smooth[0] > mid;
    for (i, &v) in smooth.iter().enumerate() {
        if !above && v > mid {
            rises.push(i);
        }
        above = v > mid;
    }
    if rises.len() < 2 {
        return vec![(times[0], times[n - 1])];
    }
    // Cut at the lowest point between consecutive rises.
    let mut cuts = vec![0];
    for w in rises.windows(2) {
        let m = (w[0]..w[1])
            .min_by(|&a, &b| smooth[a].total_cmp(&smooth[b]))
            .unwrap_or(w[0]);
        cuts.push(m);
    }
    cuts.push(n - 1);
    cuts.windows(2)
        .filter(|c| c[1] > c[0] + 10)
        .map(|c| (times[c[0]], times[c[1]]))
        .collect()
}

/// Median of a list (NaN-free); `None` when empty.
pub fn median(v: &[Real]) -> Option<Real> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(Real::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

/// The recording's joints at the two ends of a link.
pub fn link_joints(link: Link) -> (ArmJoint, ArmJoint) {
    let [(sa, pa), (sb, pb)] = link.ends();
    (ArmJoint::of(sa, pa), ArmJoint::of(sb, pb))
}

/// Medians of the link lengths and the wrist distance over frames where both joints are
/// tracked (over frames where both are at least inferred, when no frame has both tracked — as
/// for the left forearm of NTU A001).
pub fn estimate_lengths(recs: &[&Recording]) -> Links<Option<Real>> {
    Links::from_fn(|link| {
        let (a, b) = link_joints(link);
        let lengths = |tracked_only: bool| -> Vec<Real> {
            recs.iter()
                .flat_map(|r| {
                    r.frames.iter().filter_map(move |f| {
                        let (p, q) = (f.get(a)?, f.get(b)?);
                        let ok = !tracked_only
                            || (p.tracking == Tracking::Tracked && q.tracking == Tracking::Tracked);
                        ok.then(|| {
                            ((p.position[0] - q.position[0]).powi(2)
                                + (p.position[1] - q.position[1]).powi(2)
                                + (p.position[2] - q.position[2]).powi(2))
                            .sqrt()
                        })
                    })
                })
                .collect()
        };
        median(&lengths(true)).or_else(|| median(&lengths(false)))
    })
}

/// The distances of each link over the recordings' frames where both its joints are present.
pub fn raw_link_lengths(recs: &[&Recording]) -> Links<Vec<Real>> {
    Links::from_fn(|link| {
        let (a, b) = link_joints(link);
        recs.iter().flat_map(|r| r.distances(a, b)).collect()
    })
}
