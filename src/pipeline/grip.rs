//! The grip at every written sample.
//!
//! The timing re-samples the tracked joint path by a spline, and a spline through postures
//! that close the chain (both hands on the box) does not close it between them: the written
//! box could turn or stretch between tracked postures. [`hold`] projects each written sample
//! back onto the closed chain, and corrects the velocities and accelerations by the
//! derivatives of the correction, so that they stay the derivatives of the written positions.
//! (Adding projected postures halfway between the tracked ones before the timing was tried:
//! the path the timing then sees is rougher, and trajectories became 2–10× slower.)
//!
//! A projection brings the right tip's pose relative to the left tip to the one interpolated
//! between the two knots around it (the relative position linearly in direction and length,
//! the relative rotation by normalised linear interpolation) by a few damped Gauss–Newton
//! steps, each arm taking half of the correction, within the joint limits.

use crate::robot::{ChainState, DualArm};
use crate::trajectory::JointTrajectory;
use crate::{Real, UnitQuaternion, Vector3};

/// Gauss–Newton steps per projection.
const STEPS: usize = 4;
/// Damping of the least-squares steps (m or rad).
const DAMPING: Real = 1e-4;

/// The right tip's pose relative to the left tip: world-aligned position, relative rotation.
type Relative = (Vector3, UnitQuaternion);

/// The projection's workspace: both chains' states, joint limits and buffers.
struct Projector<'a> {
    robot: &'a DualArm,
    orientation: bool,
    left: ChainState,
    right: ChainState,
    limits: Vec<(Real, Real)>,
    dq: Vec<Real>,
    original: Vec<Real>,
}

/// One damped least-squares step of an arm: `q += Jᵀ (J Jᵀ + λ² I)⁻¹ e` over the first `rows`
/// rows (3: position, 6: and rotation) of the state's Jacobian, within `limits`.
fn arm_step(
    state: &ChainState,
    e: &crate::nalgebra::Vector6<Real>,
    rows: usize,
    q: &mut [Real],
    limits: &[(Real, Real)],
    dq: &mut [Real],
) -> bool {
    let j = &state.jacobian;
    let n = q.len();
    let mut jjt = crate::nalgebra::Matrix6::<Real>::identity();
    for r in 0..rows {
        for c in 0..rows {
            jjt[(r, c)] = (0..n).map(|x| j[(r, x)] * j[(c, x)]).sum();
        }
        jjt[(r, r)] += DAMPING * DAMPING;
    }
    let Some(y) = jjt.cholesky().map(|c| c.solve(e)) else {
        return false;
    };
    for (x, d) in dq.iter_mut().enumerate().take(n) {
        *d = (0..rows).map(|r| j[(r, x)] * y[r]).sum();
    }
    for ((v, d), &(lo, hi)) in q.iter_mut().zip(dq.iter()).zip(limits) {
        *v = (*v + d).clamp(lo, hi);
    }
    true
}

impl<'a> Projector<'a> {
    fn new(robot: &'a DualArm, orientation: bool) -> Self {
        let limits: Vec<(Real, Real)> = robot
            .joints()
            .map(|j| {
                (
                    j.limits.lower.unwrap_or(Real::NEG_INFINITY),
                    j.limits.upper.unwrap_or(Real::INFINITY),
                )
            })
            .collect();
        let n = limits.len();
        Self {
            robot,
            orientation,
            left: robot.left.chain.state(),
            right: robot.right.chain.state(),
            limits,
            dq: vec![0.0; n],
            original: vec![0.0; n],
        }
    }

    /// The relative pose of a posture (NaN position where FK fails).
    fn relative(&mut self, q: &[Real]) -> Relative {
        let nl = self.robot.left.chain.dof();
        let ok = self.robot.left.chain.forward(&q[..nl], &mut self.left).is_ok()
            && self.robot.right.chain.forward(&q[nl..], &mut self.right).is_ok();
        if !ok {
            return (Vector3::repeat(Real::NAN), UnitQuaternion::identity());
        }
        let (pl, pr) = (self.left.tip_pose(), self.right.tip_pose());
        (
            pr.translation.vector - pl.translation.vector,
            pl.rotation.inverse() * pr.rotation,
        )
    }

    /// Projects the posture `row` onto the relative pose interpolated at `w` between `a` and
    /// `b`, half of each correction by each arm (so that each arm's share of the correction,
    /// and its roughness, is half); `false` (and `row` unchanged) where it cannot.
    fn project(&mut self, row: &mut [Real], a: &Relative, b: &Relative, w: Real) -> bool {
        let nl = self.robot.left.chain.dof();
        if !(a.0.iter().chain(b.0.iter()).all(|v| v.is_finite())) {
            return false;
        }
        let length = a.0.norm() * (1.0 - w) + b.0.norm() * w;
        let relative = (a.0 * (1.0 - w) + b.0 * w)
            .try_normalize(1e-12)
            .map_or(a.0, |u| u * length);
        let rotation = a.1.nlerp(&b.1, w);
        self.original.copy_from_slice(row);
        let rows = if self.orientation { 6 } else { 3 };
        let (ll, lr) = self.limits.split_at(nl);
        let (dl, dr) = self.dq.split_at_mut(nl);
        for _ in 0..STEPS {
            let (ql, qr) = row.split_at_mut(nl);
            if self
                .robot
                .left
                .chain
                .forward_with_jacobian(ql, &mut self.left)
                .is_err()
                || self
                    .robot
                    .right
                    .chain
                    .forward_with_jacobian(qr, &mut self.right)
                    .is_err()
            {
                break;
            }
            let (pl, pr) = (self.left.tip_pose(), self.right.tip_pose());
            let e_pos = relative - (pr.translation.vector - pl.translation.vector);
            // The world rotation ω with exp(ω) R_r = R_l · rotation: the right tip turns by ω/2
            // and the left by −ω/2, which leaves R_lᵀ R_r = rotation. Quaternions: a product of
            // nearly orthonormal matrices can put an angle's cosine a rounding above 1 (NaN).
            let e_rot = if self.orientation {
                (pl.rotation * rotation * pr.rotation.inverse()).scaled_axis()
            } else {
                Vector3::zeros()
            };
            if e_pos.norm() < 1e-10 && e_rot.norm() < 1e-10 {
                break;
            }
            let half =
                crate::nalgebra::Vector6::new(e_pos.x, e_pos.y, e_pos.z, e_rot.x, e_rot.y, e_rot.z) * 0.5;
            if !(arm_step(&self.right, &half, rows, qr, lr, dr)
                && arm_step(&self.left, &(-half), rows, ql, ll, dl))
            {
                break;
            }
        }
        if row.iter().any(|v| !v.is_finite()) {
            row.copy_from_slice(&self.original);
            return false;
        }
        true
    }
}

/// How [`hold`] corrects: see its docs.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hold {
    /// Hold the relative rotation too (palms facing).
    pub(crate) orientation: bool,
    /// The share of each correction applied, in (0, 1].
    pub(crate) factor: Real,
    /// Smooth the corrections along the samples.
    pub(crate) smooth: bool,
}

/// Projects the samples of `trajectory` (at path times `path_times` along the knots'
/// `knot_times`) onto the closed chain of the knots' postures `knots`; `orientation`: the
/// relative rotation is held too (palms facing). `factor` (in (0, 1]) of each correction is
/// applied: less than 1 leaves that share of the box's deviation, for trajectories whose full
/// correction would break a limit. `smooth`: the corrections are smoothed along the samples
/// (binomial, 9 taps) before they are applied, which keeps their slow part (most of the box's
/// deviation) and drops the sample-to-sample part that raises the accelerations. Returns the
/// largest joint correction applied.
pub(crate) fn hold(
    robot: &DualArm,
    knots: &[Real],
    knot_times: &[Real],
    path_times: &[Real],
    trajectory: &mut JointTrajectory,
    how: Hold,
) -> Real {
    let Hold {
        orientation,
        factor,
        smooth,
    } = how;
    let m = robot.joints().count();
    let n = trajectory.len();
    if n < 3 || knot_times.len() < 2 || knots.len() != knot_times.len() * m {
        return 0.0;
    }
    let mut p = Projector::new(robot, orientation);
    let reference: Vec<Relative> = knots.chunks_exact(m).map(|q| p.relative(q)).collect();
    let mut correction = vec![0.0; n * m];
    let mut before = vec![0.0; m];
    let mut largest: Real = 0.0;
    for (k, &s) in path_times.iter().enumerate().take(n) {
        let i = knot_times
            .partition_point(|&t| t <= s)
            .clamp(1, knot_times.len() - 1)
            - 1;
        let span = knot_times[i + 1] - knot_times[i];
        let w = if span > 0.0 {
            ((s - knot_times[i]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        // At a knot there is nothing to project.
        if w <= 1e-12 || w >= 1.0 - 1e-12 {
            continue;
        }
        let row = &mut trajectory.positions[k * m..(k + 1) * m];
        before.copy_from_slice(row);
        if p.project(row, &reference[i], &reference[i + 1], w) {
            for (x, (v, o)) in row.iter_mut().zip(&before).enumerate() {
                let d = (*v - o) * factor;
                *v = o + d;
                correction[k * m + x] = d;
                largest = largest.max(d.abs());
            }
        }
    }
    if smooth && largest > 0.0 {
        const TAPS: [Real; 9] = [1.0, 8.0, 28.0, 56.0, 70.0, 56.0, 28.0, 8.0, 1.0];
        let mut smoothed = vec![0.0; n * m];
        for k in 0..n {
            for x in 0..m {
                let (mut sum, mut weight) = (0.0, 0.0);
                for (t, &c) in TAPS.iter().enumerate() {
                    if let Some(j) = (k + t).checked_sub(4).filter(|&j| j < n) {
                        sum += c * correction[j * m + x];
                        weight += c;
                    }
                }
                smoothed[k * m + x] = sum / weight;
            }
        }
        // The rests at both ends stay at rest: no correction where the path has not left its
        // first posture or has reached its last (the smoothing would spread one into them).
        let (first, last) = (knot_times[0], knot_times[knot_times.len() - 1]);
        for (k, &s) in path_times.iter().enumerate().take(n) {
            if s <= first + 1e-12 || s >= last - 1e-12 {
                smoothed[k * m..(k + 1) * m].fill(0.0);
            }
        }
        largest = 0.0;
        for k in 0..n {
            for (x, &(lo, hi)) in p.limits.iter().enumerate() {
                let i = k * m + x;
                let original = trajectory.positions[i] - correction[i];
                let v = (original + smoothed[i]).clamp(lo, hi);
                smoothed[i] = v - original;
                trajectory.positions[i] = v;
                largest = largest.max(smoothed[i].abs());
            }
        }
        correction = smoothed;
    }
    if largest > 0.0 {
        let mut dv = vec![0.0; n * m];
        crate::numeric::differentiate(&trajectory.times, &correction, m, &mut dv);
        let mut da = vec![0.0; n * m];
        crate::numeric::differentiate(&trajectory.times, &dv, m, &mut da);
        for (v, d) in trajectory.velocities.iter_mut().zip(&dv) {
            *v += d;
        }
        for (a, d) in trajectory.accelerations.iter_mut().zip(&da) {
            *a += d;
        }
    }
    largest
}
