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

use serde::{Deserialize, Serialize};

use crate::arms::{Link, Links, PerArm, Side, Skeleton};
use crate::blf::{
    constrained_rollout, BlfGains, BlfWorkspace, Constraint, CubicSpline, PathReference, SplineEnds,
};
use crate::blf::{BlfError, SplineError};
use crate::dmp::DmpError;
use crate::dmp::{Demo, Dmp, DmpSettings, Rollout, Trajectory};
use crate::settings::{self, InvalidSetting};
use crate::skeleton::prep::ArmDemo;
use crate::Real;

/// Why the correction could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CorrectionError {
    /// A length or margin that is not positive. Give positive lengths in metres.
    #[error("invalid correction setting: {0}")]
    Settings(#[from] InvalidSetting),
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CorrectionSettings {
    /// Margin `h` (m).
    pub margin: Real,
    /// Upper-arm length per arm (m).
    pub upper_arm: PerArm<Real>,
    /// Forearm length per arm (m).
    pub forearm: PerArm<Real>,
    /// Distance between the wrists while holding the object; `None` for no object.
    pub box_width: Option<Real>,
    /// DMP settings.
    pub dmp: DmpSettings,
    /// BLF gains.
    pub gains: BlfGains,
}

impl Default for CorrectionSettings {
    /// The bundled demonstrations' box and links ([`crate::skeleton::synth`]), margin 1 cm.
    fn default() -> Self {
        use crate::skeleton::synth::{BOX_WIDTH, FOREARM, UPPER_ARM};
        Self {
            margin: 0.01,
            upper_arm: PerArm::both(UPPER_ARM),
            forearm: PerArm::both(FOREARM),
            box_width: Some(BOX_WIDTH),
            dmp: DmpSettings::default(),
            gains: BlfGains::default(),
        }
    }
}

impl CorrectionSettings {
    /// Positive, finite margins and lengths (at most 10 m: this is a human arm).
    ///
    /// # Errors
    /// The first value out of range, by name.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        settings::within("margin", self.margin, 1e-6, 1.0, "within (0, 1] m")?;
        for (side, v) in self.upper_arm.iter() {
            settings::within(
                &format!("{} upper arm length", side.name()),
                *v,
                1e-3,
                10.0,
                "within [0.001, 10] m",
            )?;
        }
        for (side, v) in self.forearm.iter() {
            settings::within(
                &format!("{} forearm length", side.name()),
                *v,
                1e-3,
                10.0,
                "within [0.001, 10] m",
            )?;
        }
        if let Some(d) = self.box_width {
            settings::within("box width", d, 1e-3, 10.0, "within [0.001, 10] m")?;
        }
        Ok(())
    }
}

/// Plain and corrected paths of the six arm points.
#[derive(Debug, Clone, Serialize)]
pub struct Corrected {
    /// The plain DMP reproduction of each point.
    pub plain: Skeleton<Trajectory>,
    /// The corrected paths.
    pub corrected: Skeleton<Trajectory>,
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
    settings.validate()?;
    let dmps = Skeleton::<Dmp>::try_from_points(|side, p| {
        let d: Vec<Demo<'_>> = demos
            .iter()
            .map(|a| Demo {
                times: &a.times,
                positions: &a.joints[side][p],
                weights: Some(&a.weights[side][p]),
            })
            .collect();
        Dmp::learn(&d, 3, settings.dmp)
    })?;
    let n = demos.iter().map(|d| d.times.len()).max().unwrap_or(2).max(2);
    // One time grid for all joints: the mean duration, as many samples as the demonstrations.
    let tau = dmps.points().map(|(_, _, d)| d.tau).sum::<Real>() / 6.0;
    let joints: Skeleton<Joint<'_>> = Skeleton::from_points(|side, p| {
        let dmp = &dmps[side][p];
        Joint {
            dmp,
            plan: Rollout {
                tau,
                dt: tau / (n - 1) as Real,
                duration: tau,
                ..dmp.plan(0.01)
            },
        }
    });
    let plain = Skeleton::<Trajectory>::try_from_points(|side, p| {
        let j = &joints[side][p];
        j.dmp.rollout(&j.plan)
    })?;
    let gains = settings.gains;
    // A constrained rollout of one joint towards the sampled targets, within margin h.
    let run =
        |j: &Joint<'_>, times: &[Real], target: &[Real], h: Real| -> Result<Trajectory, CorrectionError> {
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
    let times = &plain.left.shoulder.times;
    let mut corrected = plain.clone();
    // Loop 1 per arm: proximal to distal.
    for side in Side::BOTH {
        let (pl, jt) = (&plain[side], &joints[side]);
        let e1 = run(
            &jt.elbow,
            times,
            &targets(&pl.shoulder, &pl.elbow, settings.upper_arm[side]),
            h,
        )?;
        let w1 = run(
            &jt.wrist,
            times,
            &targets(&e1, &pl.wrist, settings.forearm[side]),
            h,
        )?;
        corrected[side].elbow = e1;
        corrected[side].wrist = w1;
    }
    // The relative wrist constraint.
    if let Some(d) = settings.box_width {
        let (l, r) = (&corrected.left.wrist, &corrected.right.wrist);
        let mut tl = Vec::with_capacity(3 * l.len());
        let mut tr = Vec::with_capacity(3 * l.len());
        for k in 0..l.len() {
            let (a, b) = (l.position(k), r.position(k));
            let u = unit_towards(a, b);
            let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])];
            tl.extend((0..3).map(|c| m[c] - 0.5 * d * u[c]));
            tr.extend((0..3).map(|c| m[c] + 0.5 * d * u[c]));
        }
        corrected.left.wrist = run(&joints.left.wrist, times, &tl, 0.5 * h)?;
        corrected.right.wrist = run(&joints.right.wrist, times, &tr, 0.5 * h)?;
    }
    // Loop 2 per arm: distal to proximal.
    for side in Side::BOTH {
        let jt = &joints[side];
        let c = &corrected[side];
        let e2 = run(
            &jt.elbow,
            times,
            &targets(&c.wrist, &c.elbow, settings.forearm[side]),
            h,
        )?;
        let s2 = run(
            &jt.shoulder,
            times,
            &targets(&e2, &plain[side].shoulder, settings.upper_arm[side]),
            h,
        )?;
        corrected[side].elbow = e2;
        corrected[side].shoulder = s2;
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
    /// Smallest value over the samples.
    pub min: Real,
    /// Largest value over the samples.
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
    pub fn report(&self, raw: &Links<Vec<Real>>) -> HumanReport {
        let s = &self.settings;
        let h = s.margin;
        let figures = |link: Link, target: Real| {
            let [(sa, pa), (sb, pb)] = link.ends();
            let c = distances(&self.corrected[sa][pa], &self.corrected[sb][pb]);
            let within =
                c.iter().filter(|d| (**d - target).abs() < h).count() as Real / c.len().max(1) as Real;
            LinkFigures {
                target,
                raw: Range::of(raw.get(link)),
                plain: Range::of(&distances(&self.plain[sa][pa], &self.plain[sb][pb])),
                constrained: Range::of(&c),
                constrained_within_margin: within,
            }
        };
        let links = Link::ALL
            .into_iter()
            .filter_map(|link| {
                let target = match link {
                    Link::UpperArm(side) => s.upper_arm[side],
                    Link::Forearm(side) => s.forearm[side],
                    Link::Wrists => return None,
                };
                Some((link.name().to_owned(), figures(link, target)))
            })
            .collect();
        HumanReport {
            margin: h,
            links,
            wrist_distance: s.box_width.map(|d| figures(Link::Wrists, d)),
        }
    }
}
