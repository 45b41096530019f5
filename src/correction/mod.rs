//! The two-loop distance-correction diagram for two arms (paper Fig. 7, eqs. 23–24).
//!
//! A DMP is learned for each of the six joints (both shoulders, elbows, wrists) from the
//! aligned demonstrations, then, per arm:
//! 1. loop 1, proximal to distal: the elbow is kept within `h` of
//!    `x_s + L_se·unit(x_e − x_s)`, then the wrist within `h` of `x_e + L_ew·unit(x_w − x_e)`;
//! 2. the relative constraint (when a box is held): the wrists are kept near positions `d_w`
//!    apart along their current axis around their midpoint. The correction is split equally:
//!    each wrist is kept within `h/2` of its own target, so that the distance between them
//!    stays within `d_w ± h`;
//! 3. loop 2, distal to proximal: the elbow within `h` of `x_w + L_ew·unit(x_e − x_w)`, then
//!    the shoulder within `h` of `x_e + L_se·unit(x_s − x_e)`.
//!
//! Each step is a BLF-constrained rollout (condition 2 case 2, vector form) of that joint's
//! DMP, whose referring path is the cubic spline through the step's targets. The BLF is defined
//! only inside the margin and a raw start can violate it, so every constrained rollout starts
//! on its referring path (at `s = 1`, error 0). By the triangle inequality the final link
//! lengths are then within `L ± h`.

use serde::Serialize;

use crate::blf::{
    constrained_rollout, BlfGains, BlfWorkspace, Constraint, CubicSpline, PathReference, SplineEnds,
};
use crate::blf::{BlfError, SplineError};
use crate::dmp::DmpError;
use crate::dmp::{Demo, Dmp, DmpSettings, Rollout, Trajectory};
use crate::skeleton::prep::ArmDemo;
use crate::Real;

/// Why the correction could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CorrectionError {
    /// A length or margin that is not positive. Give positive lengths in metres.
    #[error("invalid correction setting: {0}")]
    Settings(String),
    /// Learning or rolling out a DMP failed.
    #[error(transparent)]
    Dmp(#[from] DmpError),
    /// A constrained rollout failed.
    #[error(transparent)]
    Blf(#[from] BlfError),
    /// A referring path could not be built.
    #[error(transparent)]
    Spline(#[from] SplineError),
}

/// Parameters of the correction. `Default` is the paper's: `L_se = 0.22 m`, `L_ew = 0.28 m`,
/// `d_w = 0.33 m`, `h = 0.01 m`, the paper's DMP and BLF gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CorrectionSettings {
    /// Margin `h` (m).
    pub margin: Real,
    /// Upper-arm length per arm (left, right) (m).
    pub upper_arm: [Real; 2],
    /// Forearm length per arm (m).
    pub forearm: [Real; 2],
    /// Distance between the wrists while holding the object; `None` for no object.
    pub box_width: Option<Real>,
    /// DMP settings.
    pub dmp: DmpSettings,
    /// BLF gains.
    pub gains: BlfGains,
}

impl Default for CorrectionSettings {
    fn default() -> Self {
        Self {
            margin: 0.01,
            upper_arm: [0.22; 2],
            forearm: [0.28; 2],
            box_width: Some(0.33),
            dmp: DmpSettings::default(),
            gains: BlfGains::default(),
        }
    }
}

impl CorrectionSettings {
    /// Positive, finite margins and lengths.
    ///
    /// # Errors
    /// A message naming the bad value.
    pub fn validate(&self) -> Result<(), String> {
        let mut vals = vec![("margin", self.margin)];
        vals.extend(self.upper_arm.iter().map(|v| ("upper arm length", *v)));
        vals.extend(self.forearm.iter().map(|v| ("forearm length", *v)));
        if let Some(d) = self.box_width {
            vals.push(("box width", d));
        }
        for (name, v) in vals {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive and finite, got {v}"));
            }
        }
        Ok(())
    }
}

/// Plain and corrected paths of the six joints (order of [`crate::skeleton::prep::SIX`]).
#[derive(Debug, Clone, Serialize)]
pub struct Corrected {
    /// The plain DMP reproduction of each joint.
    pub plain: Vec<Trajectory>,
    /// The corrected paths.
    pub corrected: Vec<Trajectory>,
    /// The settings used.
    pub settings: CorrectionSettings,
}

fn unit_towards(from: &[Real], to: &[Real]) -> [Real; 3] {
    let d = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if n < 1e-12 {
        [0.0, 0.0, 0.0]
    } else {
        [d[0] / n, d[1] / n, d[2] / n]
    }
}

/// `base + len · unit(toward − base)` at every sample.
fn targets(base: &Trajectory, toward: &Trajectory, len: Real) -> Vec<Real> {
    (0..base.len())
        .flat_map(|k| {
            let (b, t) = (base.position(k), toward.position(k));
            let u = unit_towards(b, t);
            [b[0] + len * u[0], b[1] + len * u[1], b[2] + len * u[2]]
        })
        .collect()
}

struct Joint<'a> {
    dmp: &'a Dmp,
    plan: Rollout,
}

/// Runs the diagram on aligned demonstrations.
///
/// # Errors
/// Invalid settings, or a DMP/BLF failure.
pub fn correct(demos: &[ArmDemo], settings: &CorrectionSettings) -> Result<Corrected, CorrectionError> {
    settings.validate().map_err(CorrectionError::Settings)?;
    let mut dmps = Vec::with_capacity(6);
    for q in 0..6 {
        let d: Vec<Demo<'_>> = demos
            .iter()
            .map(|a| Demo {
                times: &a.times,
                positions: &a.joints[q],
                weights: Some(&a.weights[q]),
            })
            .collect();
        dmps.push(Dmp::learn(&d, 3, settings.dmp)?);
    }
    let n = demos.iter().map(|d| d.times.len()).max().unwrap_or(2).max(2);
    // One time grid for all joints: the mean duration, as many samples as the demonstrations.
    let tau = dmps.iter().map(|d| d.tau).sum::<Real>() / 6.0;
    let joints: Vec<Joint<'_>> = dmps
        .iter()
        .map(|dmp| Joint {
            dmp,
            plan: Rollout {
                tau,
                dt: tau / (n - 1) as Real,
                duration: tau,
                ..dmp.plan(0.01)
            },
        })
        .collect();
    let plain: Vec<Trajectory> = joints
        .iter()
        .map(|j| j.dmp.rollout(&j.plan))
        .collect::<Result<_, _>>()?;
    let gains = settings.gains;
    // A constrained rollout of joint q towards the sampled targets, within margin h.
    let run = |q: usize, target: &[Real], h: Real| -> Result<Trajectory, CorrectionError> {
        let j = &joints[q];
        let times = &plain[q].times;
        let path = CubicSpline::new(times, target, 3, &SplineEnds::Natural)?;
        let plan = Rollout {
            start: target[..3].to_vec(),
            ..j.plan.clone()
        };
        let mut reference = PathReference {
            path,
            active: vec![(0.0, plan.duration)],
        };
        let mut ws = BlfWorkspace::new(j.dmp);
        let out = constrained_rollout(
            j.dmp,
            &plan,
            &Constraint::within(h),
            &mut reference,
            &gains,
            &mut ws,
        )?;
        Ok(out.trajectory)
    };
    let h = settings.margin;
    let mut corrected = plain.clone();
    // Loop 1 per arm (indices: 0/3 shoulder, 1/4 elbow, 2/5 wrist).
    for (arm, base) in [(0usize, 0usize), (1, 3)] {
        let (s, e, w) = (base, base + 1, base + 2);
        let e1 = run(e, &targets(&plain[s], &plain[e], settings.upper_arm[arm]), h)?;
        let w1 = run(w, &targets(&e1, &plain[w], settings.forearm[arm]), h)?;
        corrected[e] = e1;
        corrected[w] = w1;
    }
    // The relative wrist constraint.
    if let Some(d) = settings.box_width {
        let (l, r) = (&corrected[2], &corrected[5]);
        let mut tl = Vec::with_capacity(3 * l.len());
        let mut tr = Vec::with_capacity(3 * l.len());
        for k in 0..l.len() {
            let (a, b) = (l.position(k), r.position(k));
            let u = unit_towards(a, b);
            let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])];
            tl.extend((0..3).map(|c| m[c] - 0.5 * d * u[c]));
            tr.extend((0..3).map(|c| m[c] + 0.5 * d * u[c]));
        }
        let wl = run(2, &tl, 0.5 * h)?;
        let wr = run(5, &tr, 0.5 * h)?;
        corrected[2] = wl;
        corrected[5] = wr;
    }
    // Loop 2 per arm.
    for (arm, base) in [(0usize, 0usize), (1, 3)] {
        let (s, e, w) = (base, base + 1, base + 2);
        let e2 = run(
            e,
            &targets(&corrected[w], &corrected[e], settings.forearm[arm]),
            h,
        )?;
        let s2 = run(s, &targets(&e2, &plain[s], settings.upper_arm[arm]), h)?;
        corrected[e] = e2;
        corrected[s] = s2;
    }
    Ok(Corrected {
        plain,
        corrected,
        settings: *settings,
    })
}

/// Smallest and largest value of a series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Range {
    /// Minimum.
    pub min: Real,
    /// Maximum.
    pub max: Real,
}

impl Range {
    fn of(v: &[Real]) -> Option<Self> {
        (!v.is_empty()).then(|| Range {
            min: v.iter().copied().fold(Real::INFINITY, Real::min),
            max: v.iter().copied().fold(Real::NEG_INFINITY, Real::max),
        })
    }
}

/// One link length (or the wrist distance): its target and its ranges.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinkFigures {
    /// Target length (m).
    pub target: Real,
    /// Over the recordings' frames (where both joints are present).
    pub raw: Option<Range>,
    /// Over the plain DMP reproduction.
    pub plain: Option<Range>,
    /// Over the corrected output.
    pub constrained: Option<Range>,
    /// Fraction of corrected samples within `target ± margin`.
    pub constrained_within_margin: Real,
}

/// The `human` section of `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HumanReport {
    /// Margin `h` (m).
    pub margin: Real,
    /// `left_upper_arm`, `left_forearm`, `right_upper_arm`, `right_forearm`.
    pub links: std::collections::BTreeMap<String, LinkFigures>,
    /// The wrist distance, or `None` without an object.
    pub wrist_distance: Option<LinkFigures>,
}

/// Distances between two trajectories sample by sample.
pub fn distances(a: &Trajectory, b: &Trajectory) -> Vec<Real> {
    (0..a.len().min(b.len()))
        .map(|k| {
            let (p, q) = (a.position(k), b.position(k));
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .collect()
}

impl Corrected {
    /// The figures of paper Figs. 9–10: raw (from `raw`, distances per link over the
    /// recordings), plain and constrained ranges of each link and of the wrist distance.
    pub fn report(&self, raw: &[Vec<Real>; 5]) -> HumanReport {
        let s = &self.settings;
        let h = s.margin;
        let pairs = [
            ("left_upper_arm", 0, 1, s.upper_arm[0]),
            ("left_forearm", 1, 2, s.forearm[0]),
            ("right_upper_arm", 3, 4, s.upper_arm[1]),
            ("right_forearm", 4, 5, s.forearm[1]),
        ];
        let figures = |i: usize, a: usize, b: usize, target: Real| {
            let c = distances(&self.corrected[a], &self.corrected[b]);
            let within =
                c.iter().filter(|d| (**d - target).abs() < h).count() as Real / c.len().max(1) as Real;
            LinkFigures {
                target,
                raw: Range::of(&raw[i]),
                plain: Range::of(&distances(&self.plain[a], &self.plain[b])),
                constrained: Range::of(&c),
                constrained_within_margin: within,
            }
        };
        let links = pairs
            .iter()
            .enumerate()
            .map(|(i, &(name, a, b, t))| (name.to_owned(), figures(i, a, b, t)))
            .collect();
        HumanReport {
            margin: h,
            links,
            wrist_distance: s.box_width.map(|d| figures(4, 2, 5, d)),
        }
    }
}
