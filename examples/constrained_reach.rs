//! Learns a DMP from one reach, then rolls it out while its middle part must stay within 1 cm
//! of a referring path that bulges 3 cm away from the plain reproduction. Asserts that the
//! margin holds and that the goal is reached.

use bimanual::blf::{
    constrained_rollout, BlfGains, BlfWorkspace, Constraint, CubicSpline, PathReference, SplineEnds,
};
use bimanual::dmp::{Demo, Dmp, DmpSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n = 200;
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let mut pos = Vec::new();
    for &t in &times {
        let u = t / times[n - 1];
        let s = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
        pos.extend([0.3 + 0.4 * s, 0.1 * s, 0.8 - 0.2 * s]);
    }
    let demo = Demo {
        times: &times,
        positions: &pos,
        weights: None,
    };
    let dmp = Dmp::learn(&[demo], 3, DmpSettings::default().with_final_phase(0.01))?;
    let plan = bimanual::dmp::Rollout {
        duration: 1.5 * dmp.tau,
        ..dmp.plan(0.01)
    };
    let plain = dmp.rollout(&plan)?;
    // The referring path: the plain path pushed up by a smooth 3 cm bump between 0.5 and 1.5 s.
    let bumped: Vec<f64> = (0..plain.len())
        .flat_map(|k| {
            let t = plain.times[k];
            let bump = if (0.5..=1.5).contains(&t) {
                0.03 * (std::f64::consts::PI * (t - 0.5)).sin().powi(2)
            } else {
                0.0
            };
            let p = plain.position(k);
            [p[0], p[1], p[2] + bump]
        })
        .collect();
    let path = CubicSpline::new(&plain.times, &bumped, 3, &SplineEnds::Natural)?;
    let mut reference = PathReference {
        path,
        active: vec![(0.5, 1.5)],
    };
    let mut ws = BlfWorkspace::new(&dmp);
    let out = constrained_rollout(
        &dmp,
        &plan,
        &Constraint::within(0.01),
        &mut reference,
        &BlfGains::default(),
        &mut ws,
    )?;
    let worst = (0..out.trajectory.len())
        .filter(|&k| out.constrained[k])
        .map(|k| out.deviation[k])
        .fold(0.0, f64::max);
    let last = out.trajectory.position(out.trajectory.len() - 1);
    let goal_err = ((last[0] - 0.7).powi(2) + (last[1] - 0.1).powi(2) + (last[2] - 0.6).powi(2)).sqrt();
    println!(
        "{} samples, {} constrained, worst |x^c - x| = {:.5} m (margin 0.01), goal error {:.2e} m, {} sub-steps",
        out.trajectory.len(),
        out.constrained.iter().filter(|c| **c).count(),
        worst,
        goal_err,
        out.stats.substeps
    );
    assert_eq!(out.violations, 0);
    assert!(worst < 0.01);
    // 1 mm: the DMP fit's own end error with 50 basis functions is well below that.
    assert!(goal_err < 1e-3);
    Ok(())
}
