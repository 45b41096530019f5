//! What `retarget` and `correct` (and whatever runs a whole job) print: the progress, the
//! robot's figures, the verdict's exit status.

use std::process::ExitCode;

use bimanual::arms::{PerArm, Side};
use bimanual::ik::Tracked;
use bimanual::pipeline::{Progress, RobotReport};
use bimanual::Real;

/// A progress display on stderr: a line per recording, a bar per tracking pass.
pub(crate) fn progress_printer() -> impl FnMut(Progress<'_>) {
    let mut bar = indicatif::ProgressBar::hidden();
    move |p| match p {
        Progress::Read { file, format, frames } => {
            eprintln!("read {} ({format:?}, {frames} frames)", file.display());
        }
        Progress::Correcting {
            demonstrations,
            recordings,
        } => eprintln!("correcting {demonstrations} demonstrations ({recordings} recordings)..."),
        Progress::Tracking { steps, slowdown } => {
            bar = indicatif::ProgressBar::new(steps as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "tracking (clock ×{msg}) {bar:30} {pos}/{len} steps {elapsed}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar.set_message(format!("{slowdown:.3}"));
        }
        Progress::Tracked { step } => {
            bar.set_position(step as u64 + 1);
            if step + 1 == bar.length().unwrap_or(0) as usize {
                bar.finish_and_clear();
            }
        }
        Progress::Damping { steps } => {
            bar = indicatif::ProgressBar::new(steps as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "tracking, damped {bar:30} {pos}/{len} steps {elapsed}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
        }
        Progress::Placing => eprintln!("searching the placement..."),
        Progress::SlowingDown { lagging, slowdown } => {
            bar.finish_and_clear();
            eprintln!("{lagging} steps lag the human: slowing the clock to ×{slowdown:.3}");
        }
        _ => {}
    }
}

/// Prints the robot's figures and the verdict.
pub(crate) fn print_robot(rb: &RobotReport, tracked: &Tracked) {
    if let Some(p) = &rb.placement_search {
        // `+ 0.0`: a mirrored axis is often written −0, printed as 0.
        let axis = |a: [Real; 3]| format!("[{:.0}, {:.0}, {:.0}]", a[0] + 0.0, a[1] + 0.0, a[2] + 0.0);
        // Scale, offset, yaw (where turned) and tool axes of a placement, in words.
        let placed = |scale: Real, offset: [Real; 3], yaw: Real, axes: &PerArm<[Real; 3]>| {
            let turned = if yaw == 0.0 {
                String::new()
            } else {
                format!(", yaw {yaw:+.2} rad")
            };
            format!(
                "scale ×{scale:.3}, offset [{:.3}, {:.3}, {:.3}] m{turned}, tool axes {} / {}",
                offset[0],
                offset[1],
                offset[2],
                axis(axes.left),
                axis(axes.right)
            )
        };
        println!(
            "placement {}: {}{}, {} candidates in {:.2} s",
            if p.automatic {
                "searched"
            } else {
                "from the robot TOML"
            },
            placed(p.scale_factor, p.offset, p.yaw, &p.tool_axis),
            if p.tool_axis_inferred { " (inferred)" } else { "" },
            p.candidates,
            p.seconds
        );
        if !p.why.is_empty() {
            println!("  why: {}", p.why);
        }
        if let Some(f) = &p.first_choice {
            let turned_grip = p.grip == bimanual::pipeline::Grip::OneWristTurned;
            let what = match (f.yaw == p.yaw, turned_grip) {
                (true, false) if p.lag_counted => {
                    "the placement and palm axes were chosen again with its lagging steps counted against them"
                }
                (true, false) => {
                    "the placement was chosen again without the mapping, among deviations whose lag a slower clock may mend"
                }
                (true, true) => "no mirrored pair of palm axes held: one wrist turned",
                (false, false) => "the motion was turned about the vertical",
                (false, true) => "the motion was turned about the vertical, and held with one wrist turned",
            };
            println!(
                "  chosen again: the first choice ({}) left {} steps out of reach with the clock slowed ×{:.3}; {what}",
                placed(f.scale_factor, f.offset, f.yaw, &f.tool_axis),
                f.unreachable_steps,
                f.slowdown
            );
        }
        if p.grip == bimanual::pipeline::Grip::OneWristTurned {
            eprintln!(
                "warning: no mirrored pair of palm axes holds this motion: the object is held with one wrist turned from rest (tool axes {} / {}); give [left]/[right] tool_axis in the robot TOML to choose",
                axis(p.tool_axis.left),
                axis(p.tool_axis.right)
            );
        }
        if p.below_floor {
            eprintln!(
                "warning: the motion is scaled by {:.2} of the {} mapping (below {}): the robot cannot reach it at its own size",
                p.scale_factor,
                p.mapping.replace('_', "-"),
                bimanual::pipeline::SCALE_FLOOR
            );
        }
    }
    let dist = tracked.tip_distances();
    println!(
        "robot {}: {} steps, {} solver failures, {} unreachable, {} relaxed, tip error rms {:.4} / {:.4} m, \
         tip distance [{:.4}, {:.4}] m, min arm distance {}, clock ×{:.3}",
        rb.name,
        rb.steps,
        rb.solver_failures,
        rb.unreachable_steps,
        rb.qp_relaxed_relative,
        rb.ee_position_error[Side::Left].rms,
        rb.ee_position_error[Side::Right].rms,
        dist.iter().copied().fold(Real::INFINITY, Real::min),
        dist.iter().copied().fold(0.0, Real::max),
        rb.min_arm_distance.map_or("n/a".into(), |d| format!("{d:.4} m")),
        rb.slowdown * rb.time_scale
    );
    let d = &rb.damped_pass;
    if d.motion_weight > 0.0 {
        match (d.written_weight, &d.why) {
            (Some(_), None) => println!("damped pass (motion weight {:e}): written", d.motion_weight),
            (Some(w), Some(why)) => println!(
                "damped pass (motion weight {:e}): written at {w:.0e} ({why})",
                d.motion_weight
            ),
            (None, why) => println!(
                "damped pass (motion weight {:e}): not written, {}",
                d.motion_weight,
                why.as_deref().unwrap_or("")
            ),
        }
    }
    if rb.trajectory.tracking_rate > rb.trajectory.rate {
        println!(
            "tracked at {:.0} Hz, written at {:.0} Hz: at {:.0} Hz the box was not held between the tracked postures",
            rb.trajectory.tracking_rate, rb.trajectory.rate, rb.trajectory.rate
        );
    }
    if let Some(f) = &rb.fidelity {
        println!(
            "fidelity (arm lengths): height error {:.3}, reach error {:.3}, travel ×{:.2}, elbow angle {}, duration ×{:.2}",
            f.height_error,
            f.reach_error,
            f.travel_ratio,
            f.elbow_angle_error_deg
                .map_or("n/a".into(), |a| format!("{a:.1}°")),
            f.duration_ratio
        );
        let r = &f.reversals;
        let count = |c: &bimanual::pipeline::ReversalCount| {
            format!("{} (most {}, {})", c.total, c.worst, c.worst_series)
        };
        println!(
            "reversals by {} rad: joints {}; arms' directions robot {}, human {}",
            r.hysteresis,
            count(&r.joints),
            r.robot_arms.as_ref().map_or("n/a".into(), count),
            count(&r.human_arms)
        );
        for w in &f.warnings {
            eprintln!("warning: {w}");
        }
    }
    let t = &rb.trajectory;
    if let Some(s) = t
        .slower
        .as_ref()
        .filter(|s| s.ratio > bimanual::pipeline::SLOWER_WARN)
    {
        eprintln!("warning: {}", s.sentence(t.demo_duration));
    }
    if let Some(y) = rb.facing_yielded.filter(|y| y.steps > 0) {
        println!(
            "palms facing gave way at {} steps (worst {:.3} rad): the tips and the box come first",
            y.steps, y.worst_angle
        );
    }
}

/// The exit status of a finished job: 0 when the verdict is ok, 3 otherwise (with the worst
/// miss on stderr).
pub(crate) fn verdict_status(rb: &RobotReport) -> ExitCode {
    match rb.verdict.worst() {
        None => ExitCode::SUCCESS,
        Some(m) => {
            let more = rb.verdict.misses.len() - 1;
            eprintln!(
                "missed tolerance: {}{}\n  hint: {}",
                m.message,
                if more > 0 {
                    format!(" (and {more} more in report.json robot.verdict)")
                } else {
                    String::new()
                },
                m.hint
            );
            ExitCode::from(3)
        }
    }
}
