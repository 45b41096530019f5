//! The obstacle experiments' figures (analogues of the paper's Figs. 3 and 4).

use std::path::Path;

use crate::arms::{Link, Links, Side};
use std::sync::Once;

use plotters::prelude::*;

use crate::obstacle::{ObstacleRun, Path2};
use crate::output::{png_atomic, OutputError};
use crate::Real;

static FONTS: Once = Once::new();

/// Registers DejaVu Sans as plotters' "sans-serif" (once per process).
pub(crate) fn register_fonts() {
    FONTS.call_once(|| {
        // The bytes are a valid TrueType font shipped by the dejavu crate; if registration
        // failed anyway, drawing text reports FontUnavailable, which png_atomic returns.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn map_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    title: &str,
) -> Result<Chart<'a, 'b>, String> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(32)
        .build_cartesian_2d(0.0..20.0, 0.0..16.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (cm)")
        .y_desc("y (cm)")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

fn draw_obstacles(chart: &mut Chart<'_, '_>, run: &ObstacleRun) -> Result<(), String> {
    for (name, vertices, velocity) in &run.obstacles {
        let colour = if name == "added_triangle" {
            RGBColor(70, 110, 220)
        } else if velocity[0] != 0.0 || velocity[1] != 0.0 {
            RGBColor(240, 150, 40)
        } else if run.figures.scenario == "moving" {
            RGBColor(70, 110, 220)
        } else {
            RGBColor(240, 150, 40)
        };
        let pts: Vec<(Real, Real)> = vertices.iter().map(|v| (v[0], v[1])).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(pts, colour.mix(0.55).filled())))
            .map_err(err)?;
    }
    for (i, (_, vertices)) in run.snapshots.iter().enumerate() {
        let mut pts: Vec<(Real, Real)> = vertices.iter().map(|v| (v[0], v[1])).collect();
        pts.push(pts[0]);
        let alpha = 0.3 + 0.35 * i as f64;
        chart
            .draw_series(std::iter::once(PathElement::new(
                pts,
                RGBColor(200, 100, 20).mix(alpha).stroke_width(2),
            )))
            .map_err(err)?;
    }
    Ok(())
}

fn line(
    chart: &mut Chart<'_, '_>,
    p: &Path2,
    colour: RGBColor,
    width: u32,
    label: &str,
) -> Result<(), String> {
    let s = chart
        .draw_series(LineSeries::new(
            p.xy.iter().map(|q| (q[0], q[1])),
            colour.stroke_width(width),
        ))
        .map_err(err)?;
    if !label.is_empty() {
        s.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
    }
    Ok(())
}

fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)
}

fn constraint_points(chart: &mut Chart<'_, '_>, run: &ObstacleRun, colour: RGBColor) -> Result<(), String> {
    chart
        .draw_series(
            run.constraint_points
                .iter()
                .map(|p| Circle::new((p[0], p[1]), 3, colour.filled())),
        )
        .map_err(err)?;
    Ok(())
}

fn sub(p: &Path2, keep: impl Fn(usize) -> bool) -> Path2 {
    let idx: Vec<usize> = (0..p.xy.len()).filter(|&k| keep(k)).collect();
    Path2 {
        t: idx.iter().map(|&k| p.t[k]).collect(),
        xy: idx.iter().map(|&k| p.xy[k]).collect(),
    }
}

/// Fig. 3 analogue: (a) demonstrations and the plain DMP, (b) the interpolated referring path,
/// (c) the extended-DMP referring path, (d) the constrained result with its margin.
///
/// # Errors
/// [`OutputError`].
pub fn plot_static(run: &ObstacleRun, path: &Path) -> Result<(), OutputError> {
    png_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (1200, 1000)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let panels = root.split_evenly((2, 2));
        let red = RGBColor(220, 40, 40);
        let blue = RGBColor(30, 80, 200);
        let green = RGBColor(30, 160, 60);
        let grey = RGBColor(120, 120, 120);
        // The demonstrations' first half is sub-skill 1 (100 of 199 points); the plain path's
        // sub-skill 1 ends where its sub-skill-2 samples (the active flags' range) begin.
        let n1 = run.plain.xy.len() - run.reference.xy.len() + 1;
        let first_sub: Vec<bool> = (0..run.plain.xy.len()).map(|k| k < n1).collect();
        // (a)
        let mut c = map_chart(&panels[0], "(a) demonstrations and plain DMP")?;
        draw_obstacles(&mut c, run)?;
        for (i, d) in run.demos.iter().enumerate() {
            line(&mut c, d, grey, 1, if i == 0 { "demonstrations" } else { "" })?;
        }
        line(
            &mut c,
            &sub(&run.plain, |k| first_sub.get(k).copied().unwrap_or(false)),
            blue,
            2,
            "DMP sub-skill 1",
        )?;
        line(
            &mut c,
            &sub(&run.plain, |k| !first_sub.get(k).copied().unwrap_or(false)),
            red,
            2,
            "DMP sub-skill 2",
        )?;
        legend(&mut c)?;
        // (b)
        let mut c = map_chart(&panels[1], "(b) referring path by interpolation")?;
        draw_obstacles(&mut c, run)?;
        line(&mut c, &run.plain, red, 1, "plain DMP")?;
        line(&mut c, &run.reference, BLACK, 2, "referring path")?;
        constraint_points(&mut c, run, blue)?;
        legend(&mut c)?;
        // (c)
        let mut c = map_chart(&panels[2], "(c) referring path by extended DMPs")?;
        draw_obstacles(&mut c, run)?;
        if let Some(e) = &run.extended {
            line(&mut c, e, blue, 2, "extended DMPs")?;
        }
        constraint_points(&mut c, run, blue)?;
        legend(&mut c)?;
        // (d)
        let mut c = map_chart(&panels[3], "(d) constrained DMP, margin h = 0.5 cm")?;
        draw_obstacles(&mut c, run)?;
        let h = run.figures.margin;
        // The margin as a band of discs of radius h around the active referring points.
        let area = c.plotting_area();
        let offset = run.active.len() - run.reference.xy.len();
        for (k, p) in run.reference.xy.iter().enumerate() {
            if run.active.get(k + offset).copied().unwrap_or(false) {
                let (x0, _) = area.map_coordinate(&(p[0], p[1]));
                let (x1, _) = area.map_coordinate(&(p[0] + h, p[1]));
                let r = (x1 - x0).unsigned_abs();
                area.draw(&Circle::new((p[0], p[1]), r, grey.mix(0.25).filled()))
                    .map_err(err)?;
            }
        }
        line(&mut c, &run.plain, RGBColor(240, 140, 140), 1, "plain DMP")?;
        line(
            &mut c,
            &sub(&run.reference, |k| {
                run.active.get(k + offset).copied().unwrap_or(false)
            }),
            BLACK,
            1,
            "referring path",
        )?;
        line(&mut c, &run.constrained, green, 2, "constrained DMP")?;
        legend(&mut c)?;
        root.present().map_err(err)
    })
}

/// Fig. 4 analogue: the static and moving obstacles (snapshots), the plain and the constrained
/// paths and the referring points.
///
/// # Errors
/// [`OutputError`].
pub fn plot_moving(run: &ObstacleRun, path: &Path) -> Result<(), OutputError> {
    png_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (900, 760)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut c = map_chart(&root, "moving convex obstacle, margin h = 0.8 cm")?;
        draw_obstacles(&mut c, run)?;
        line(&mut c, &run.plain, RGBColor(220, 40, 40), 1, "plain DMP")?;
        line(
            &mut c,
            &sub(&run.reference, |k| run.active[k]),
            BLACK,
            1,
            "referring points (active)",
        )?;
        line(
            &mut c,
            &run.constrained,
            RGBColor(30, 160, 60),
            2,
            "constrained DMP",
        )?;
        legend(&mut c)?;
        root.present().map_err(err)
    })
}

/// Fig. 9–10 analogue: each link length and the wrist distance over normalised time — plain
/// DMP (dashed red), constrained (green) — with the margin band.
///
/// # Errors
/// [`OutputError`].
pub fn plot_links(
    result: &crate::correction::Corrected,
    raw: &Links<Vec<Real>>,
    path: &Path,
) -> Result<(), OutputError> {
    let s = &result.settings;
    let panels: Vec<(String, Link, Real, &[Real])> = Link::ALL
        .into_iter()
        .filter_map(|link| {
            let target = match link {
                Link::UpperArm(side) => s.upper_arm[side],
                Link::Forearm(side) => s.forearm[side],
                Link::Wrists => s.box_width?,
            };
            Some((
                link.name().replace('_', " "),
                link,
                target,
                raw.get(link).as_slice(),
            ))
        })
        .collect();
    png_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (1000, 260 * panels.len() as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let areas = root.split_evenly((panels.len(), 1));
        for (area, (name, link, target, raw)) in areas.iter().zip(&panels) {
            let [(sa, pa), (sb, pb)] = link.ends();
            let plain = crate::correction::distances(&result.plain[sa][pa], &result.plain[sb][pb]);
            let cons = crate::correction::distances(&result.corrected[sa][pa], &result.corrected[sb][pb]);
            let t = &result.corrected[sa][pa].times;
            let tmax = t.last().copied().unwrap_or(1.0);
            let lo = plain
                .iter()
                .chain(&cons)
                .chain(raw.iter())
                .copied()
                .fold(target - 2.0 * s.margin, Real::min)
                - 0.01;
            let hi = plain
                .iter()
                .chain(&cons)
                .chain(raw.iter())
                .copied()
                .fold(target + 2.0 * s.margin, Real::max)
                + 0.01;
            let mut c = ChartBuilder::on(area)
                .caption(
                    format!("{name}: target {target:.3} m ± {:.3}", s.margin),
                    ("sans-serif", 16),
                )
                .margin(6)
                .x_label_area_size(26)
                .y_label_area_size(50)
                .build_cartesian_2d(0.0..tmax, lo..hi)
                .map_err(err)?;
            c.configure_mesh()
                .x_desc("t (s)")
                .y_desc("m")
                .draw()
                .map_err(err)?;
            c.draw_series(std::iter::once(Rectangle::new(
                [(0.0, target - s.margin), (tmax, target + s.margin)],
                RGBColor(120, 200, 120).mix(0.25).filled(),
            )))
            .map_err(err)?;
            // The recordings' range of this distance (their frames are not on the DMP's grid).
            let (rmin, rmax) = raw
                .iter()
                .fold((Real::INFINITY, Real::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            if rmin.is_finite() {
                let grey = RGBColor(110, 110, 110);
                for y in [rmin, rmax] {
                    c.draw_series(DashedLineSeries::new(
                        [(0.0, y), (tmax, y)],
                        6,
                        4,
                        grey.stroke_width(1),
                    ))
                    .map_err(err)?;
                }
                c.draw_series(std::iter::empty::<Circle<(Real, Real), i32>>())
                    .map_err(err)?
                    .label("raw range (recordings)")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], grey));
            }
            c.draw_series(LineSeries::new(
                t.iter().copied().zip(plain.iter().copied()),
                RGBColor(220, 40, 40).stroke_width(1),
            ))
            .map_err(err)?
            .label("plain DMP")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(220, 40, 40)));
            c.draw_series(LineSeries::new(
                t.iter().copied().zip(cons.iter().copied()),
                RGBColor(30, 140, 50).stroke_width(2),
            ))
            .map_err(err)?
            .label("constrained DMP")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(30, 140, 50)));
            legend(&mut c)?;
        }
        root.present().map_err(err)
    })
}

/// Fig. 8 analogue: the six joints' paths seen from the sensor (camera x across, y up) and from
/// above (x across, z depth): plain DMP (thin) and corrected (thick); left arm blue, right red.
///
/// # Errors
/// [`OutputError`].
pub fn plot_paths(result: &crate::correction::Corrected, path: &Path) -> Result<(), OutputError> {
    png_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (1200, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let halves = root.split_evenly((1, 2));
        for (area, (title, axis)) in halves
            .iter()
            .zip([("front view (x, y)", 1usize), ("top view (x, z)", 2usize)])
        {
            let all = result
                .plain
                .points()
                .chain(result.corrected.points())
                .map(|(_, _, tr)| tr);
            let (mut x0, mut x1, mut y0, mut y1) = (
                Real::INFINITY,
                Real::NEG_INFINITY,
                Real::INFINITY,
                Real::NEG_INFINITY,
            );
            for tr in all {
                for k in 0..tr.len() {
                    let p = tr.position(k);
                    x0 = x0.min(p[0]);
                    x1 = x1.max(p[0]);
                    y0 = y0.min(p[axis]);
                    y1 = y1.max(p[axis]);
                }
            }
            let pad = 0.05;
            let mut c = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(26)
                .y_label_area_size(44)
                .build_cartesian_2d(x0 - pad..x1 + pad, y0 - pad..y1 + pad)
                .map_err(err)?;
            c.configure_mesh()
                .x_desc("x (m)")
                .y_desc(if axis == 1 { "y (m)" } else { "z (m)" })
                .draw()
                .map_err(err)?;
            for (side, point, plain) in result.plain.points() {
                let colour = match side {
                    Side::Left => RGBColor(30, 80, 200),
                    Side::Right => RGBColor(210, 40, 40),
                };
                let corrected = &result.corrected[side][point];
                for (tr, width, alpha) in [(plain, 1, 0.45), (corrected, 2, 1.0)] {
                    c.draw_series(LineSeries::new(
                        (0..tr.len()).map(|k| (tr.position(k)[0], tr.position(k)[axis])),
                        colour.mix(alpha).stroke_width(width),
                    ))
                    .map_err(err)?;
                }
            }
        }
        root.present().map_err(err)
    })
}

/// The robot side of the main job, as series for [`plot_robot`].
#[derive(Debug, Clone, Copy)]
pub struct RobotSeries<'a> {
    /// Time stamps (s).
    pub times: &'a [Real],
    /// Joint names, in column order.
    pub names: &'a [String],
    /// Positions, `samples × joints`.
    pub positions: &'a [Real],
    /// Position limits per joint.
    pub limits: &'a [(Option<Real>, Option<Real>)],
    /// Time stamps of the tracked steps (s, the demonstration's clock): the tip panels' axis.
    pub step_times: &'a [Real],
    /// Tip position errors (left, right) per tracked step (m).
    pub tip_errors: crate::arms::PerArm<&'a [Real]>,
    /// Distance between the tips per sample (m).
    pub tip_distance: &'a [Real],
    /// The object's width and its tolerance, when one is held.
    pub box_band: Option<(Real, Real)>,
}

/// Joint angles over time with their limits (one small panel per joint), the tip tracking
/// errors, and the distance between the tips with its tolerance band.
///
/// # Errors
/// [`OutputError`].
pub fn plot_robot(r: &RobotSeries<'_>, path: &Path) -> Result<(), OutputError> {
    let m = r.names.len();
    let rows = m.div_ceil(2) + 1;
    png_atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (1200, 170 * rows as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (top, bottom) = root.split_vertically(170 * (rows as u32 - 1));
        let joints = top.split_evenly((rows - 1, 2));
        let tmax = r.times.last().copied().unwrap_or(1.0).max(1e-9);
        for (j, area) in joints.iter().enumerate().take(m) {
            let q: Vec<Real> = (0..r.times.len()).map(|k| r.positions[k * m + j]).collect();
            let (lo, hi) = r.limits[j];
            let qmin = q.iter().copied().fold(Real::INFINITY, Real::min);
            let qmax = q.iter().copied().fold(Real::NEG_INFINITY, Real::max);
            let ymin = lo.unwrap_or(qmin).min(qmin) - 0.1;
            let ymax = hi.unwrap_or(qmax).max(qmax) + 0.1;
            let mut c = ChartBuilder::on(area)
                .caption(&r.names[j], ("sans-serif", 13))
                .margin(4)
                .x_label_area_size(18)
                .y_label_area_size(40)
                .build_cartesian_2d(0.0..tmax, ymin..ymax)
                .map_err(err)?;
            c.configure_mesh()
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(err)?;
            for l in [lo, hi].into_iter().flatten() {
                c.draw_series(DashedLineSeries::new(
                    [(0.0, l), (tmax, l)],
                    5,
                    3,
                    RGBColor(200, 60, 60).stroke_width(1),
                ))
                .map_err(err)?;
            }
            c.draw_series(LineSeries::new(
                r.times.iter().copied().zip(q.iter().copied()),
                RGBColor(30, 80, 200).stroke_width(2),
            ))
            .map_err(err)?;
        }
        let halves = bottom.split_evenly((1, 2));
        let tmax = r.step_times.last().copied().unwrap_or(1.0).max(1e-9);
        let emax = r
            .tip_errors
            .iter()
            .flat_map(|(_, e)| e.iter())
            .copied()
            .fold(1e-4, Real::max)
            * 1.1;
        let mut c = ChartBuilder::on(&halves[0])
            .caption(
                "tip position error (m) over the demonstration's time (s)",
                ("sans-serif", 13),
            )
            .margin(4)
            .x_label_area_size(18)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..tmax, 0.0..emax)
            .map_err(err)?;
        c.configure_mesh().draw().map_err(err)?;
        for ((_, e), colour) in r
            .tip_errors
            .iter()
            .zip([RGBColor(30, 80, 200), RGBColor(210, 40, 40)])
        {
            c.draw_series(LineSeries::new(
                r.step_times.iter().copied().zip(e.iter().copied()),
                colour.stroke_width(2),
            ))
            .map_err(err)?;
        }
        let dmin = r.tip_distance.iter().copied().fold(Real::INFINITY, Real::min);
        let dmax = r.tip_distance.iter().copied().fold(Real::NEG_INFINITY, Real::max);
        let (blo, bhi) = r
            .box_band
            .map_or((dmin, dmax), |(w, t)| (w - 2.0 * t, w + 2.0 * t));
        let mut c = ChartBuilder::on(&halves[1])
            .caption(
                "distance between the tips (m) over the demonstration's time (s)",
                ("sans-serif", 13),
            )
            .margin(4)
            .x_label_area_size(18)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..tmax, dmin.min(blo) - 0.005..dmax.max(bhi) + 0.005)
            .map_err(err)?;
        c.configure_mesh().draw().map_err(err)?;
        if let Some((w, t)) = r.box_band {
            c.draw_series(std::iter::once(Rectangle::new(
                [(0.0, w - t), (tmax, w + t)],
                RGBColor(120, 200, 120).mix(0.25).filled(),
            )))
            .map_err(err)?;
        }
        c.draw_series(LineSeries::new(
            r.step_times.iter().copied().zip(r.tip_distance.iter().copied()),
            RGBColor(30, 140, 50).stroke_width(2),
        ))
        .map_err(err)?;
        root.present().map_err(err)
    })
}
