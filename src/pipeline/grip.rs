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
//! steps on the right arm's joints, within their limits.

use crate::robot::{ChainState, DualArm};
use crate::trajectory::JointTrajectory;
use crate::{Real, UnitQuaternion, Vector3};

/// Gauss–Newton steps per projection.
const STEPS: usize = 4;
/// Damping of the least-squares steps (m or rad).
const DAMPING: Real = 1e-4;

/// The right tip's pose relative to the left tip: world-aligned position, relative rotation.
type Relative = (Vector3, UnitQuaternion);

/// The projection's workspace: both chains' states and the right arm's buffers.
struct Projector<'a> {
    robot: &'a DualArm,
    orientation: bool,
    left: ChainState,
    right: ChainState,
    limits: Vec<(Real, Real)>,
    dq: Vec<Real>,
    original: Vec<Real>,
}

impl<'a> Projector<'a> {
    fn new(robot: &'a DualArm, orientation: bool) -> Self {
        let limits: Vec<(Real, Real)> = robot
            .right
            .chain
            .joints()
            .iter()
            .map(|j| {
                (
                    j.limits.lower.unwrap_or(Real::NEG_INFINITY),
                    j.limits.upper.unwrap_or(Real::INFINITY),
                )
            })
            .collect();
        let nr = limits.len();
        Self {
            robot,
            orientation,
            left: robot.left.chain.state(),
            right: robot.right.chain.state(),
            limits,
            dq: vec![0.0; nr],
            original: vec![0.0; nr],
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
    /// `b`; `false` (and `row` unchanged) where it cannot.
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
        if self.robot.left.chain.forward(&row[..nl], &mut self.left).is_err() {
            return false;
        }
        let left = self.left.tip_pose();
        let want_position = left.translation.vector + relative;
        let want_rotation = left.rotation * rotation;
        self.original.copy_from_slice(&row[nl..]);
        let rows = if self.orientation { 6 } else { 3 };
        for _ in 0..STEPS {
            if self
                .robot
                .right
                .chain
                .forward_with_jacobian(&row[nl..], &mut self.right)
                .is_err()
            {
                break;
            }
            let e_pos = want_position - self.right.tip_position();
            // Quaternions: a product of nearly orthonormal matrices can put an angle's cosine a
            // rounding above 1 (NaN).
            let e_rot = if self.orientation {
                (want_rotation * self.right.tip_pose().rotation.inverse()).scaled_axis()
            } else {
                Vector3::zeros()
            };
            if e_pos.norm() < 1e-10 && e_rot.norm() < 1e-10 {
                break;
            }
            // dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e over the rows in use (3 or 6).
            let j = &self.right.jacobian;
            let nr = self.dq.len();
            let mut jjt = crate::nalgebra::Matrix6::<Real>::identity();
            for r in 0..rows {
                for c in 0..rows {
                    jjt[(r, c)] = (0..nr).map(|x| j[(r, x)] * j[(c, x)]).sum();
                }
                jjt[(r, r)] += DAMPING * DAMPING;
            }
            let e = crate::nalgebra::Vector6::new(e_pos.x, e_pos.y, e_pos.z, e_rot.x, e_rot.y, e_rot.z);
            let Some(y) = jjt.cholesky().map(|c| c.solve(&e)) else {
                break;
            };
            for (x, d) in self.dq.iter_mut().enumerate() {
                *d = (0..rows).map(|r| j[(r, x)] * y[r]).sum();
            }
            for ((v, d), &(lo, hi)) in row[nl..].iter_mut().zip(&self.dq).zip(&self.limits) {
                *v = (*v + d).clamp(lo, hi);
            }
        }
        if row[nl..].iter().any(|v| !v.is_finite()) {
            row[nl..].copy_from_slice(&self.original);
            return false;
        }
        true
    }
}

/// Projects the samples of `trajectory` (at path times `path_times` along the knots'
/// `knot_times`) onto the closed chain of the knots' postures `knots`; `orientation`: the
/// relative rotation is held too (palms facing). Returns the largest joint correction.
pub(crate) fn hold(
    robot: &DualArm,
    knots: &[Real],
    knot_times: &[Real],
    path_times: &[Real],
    trajectory: &mut JointTrajectory,
    orientation: bool,
) -> Real {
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
            for (x, (v, o)) in row.iter().zip(&before).enumerate() {
                correction[k * m + x] = v - o;
                largest = largest.max((v - o).abs());
            }
        }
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
