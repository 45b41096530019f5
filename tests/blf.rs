//! The BLF constrained rollout: the margin holds in discrete time for any step (property tests,
//! checked independently of the rollout's own counter), the exact error-space integrator
//! agrees with a direct integration of eq. (14), and the state converges to the goal when the
//! referring path does (Assumption 1).

use bimanual::blf::{
    constrained_rollout, delta_u, BlfError, BlfGains, BlfWorkspace, Condition, ConstantReference, Constraint,
    CubicSpline, Form, Margin, PathReference, RefSample, Reference, SplineEnds,
};
use bimanual::dmp::{Demo, Dmp, DmpSettings, DmpState, Rollout, RolloutWorkspace};
use proptest::prelude::*;

/// A DMP of dimension `dim` learned from a smooth reach.
fn dmp(dim: usize) -> Dmp {
    let n = 100;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let mut pos = Vec::new();
    for &t in &times {
        for q in 0..dim {
            let u = 10.0 * t.powi(3) - 15.0 * t.powi(4) + 6.0 * t.powi(5);
            pos.push(0.2 * q as f64 + (0.5 + 0.1 * q as f64) * u + 0.05 * (3.0 * t + q as f64).sin());
        }
    }
    let demo = Demo {
        times: &times,
        positions: &pos,
        weights: None,
    };
    Dmp::learn(&[demo], dim, DmpSettings::default()).unwrap()
}

/// `x^c(t) = start + e0 + Σ A_i (sin(ω_i t + φ_i) − sin φ_i)` (so `x^c(0) = start + e0`).
#[derive(Debug, Clone)]
struct Wavy {
    base: Vec<f64>,
    amp: Vec<[f64; 2]>,
    omega: [f64; 2],
    phase: [f64; 2],
}

impl Reference for Wavy {
    fn dim(&self) -> usize {
        self.base.len()
    }
    fn sample(&mut self, t: f64, _s: &DmpState, out: &mut RefSample) -> bool {
        for q in 0..self.base.len() {
            let (mut p, mut v, mut a) = (self.base[q], 0.0, 0.0);
            for i in 0..2 {
                let (am, w, ph) = (self.amp[q][i], self.omega[i], self.phase[i]);
                p += am * ((w * t + ph).sin() - ph.sin());
                v += am * w * (w * t + ph).cos();
                a -= am * w * w * (w * t + ph).sin();
            }
            out.pos[q] = p;
            out.vel[q] = v;
            out.acc[q] = a;
        }
        true
    }
}

/// Does `e` satisfy the condition at time `t`? Written from eq. (6) directly.
fn satisfied(cond: &Condition, form: Form, e: &[f64], t: f64, start_side: &[f64]) -> bool {
    let h = |m: &Margin| m.eval(t).0;
    let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt();
    match (cond, form) {
        (Condition::StayWithin(m), Form::Vector) => norm < h(m),
        (Condition::StayOutside(m), Form::Vector) => norm > h(m),
        (Condition::StayWithin(m), Form::PerCoordinate) => e.iter().all(|v| v.abs() < h(m)),
        (Condition::StayOutside(m), Form::PerCoordinate) => e
            .iter()
            .zip(start_side)
            .all(|(v, s0)| v.abs() > h(m) && v.signum() == s0.signum()),
        (Condition::Band { lower, upper }, _) => e.iter().all(|v| *v > h(lower) && *v < h(upper)),
        (Condition::OutsideBand { lower, upper }, _) => e.iter().zip(start_side).all(|(v, s0)| {
            if *s0 >= h(upper) {
                *v > h(upper)
            } else {
                *v < h(lower)
            }
        }),
    }
}

#[derive(Debug, Clone)]
struct Case {
    dim: usize,
    class: u8,
    h: f64,
    frac: Vec<f64>,
    dir: Vec<f64>,
    amp: Vec<[f64; 2]>,
    omega: [f64; 2],
    phase: [f64; 2],
    dt: f64,
    tau: f64,
    steps: usize,
}

fn case() -> impl Strategy<Value = Case> {
    (
        1usize..=3,
        0u8..6,
        0.01f64..2.0,
        1e-3f64..0.5,
        0.5f64..3.0,
        5usize..150,
    )
        .prop_flat_map(|(dim, class, h, dt, tau, steps)| {
            (
                proptest::collection::vec(0.0f64..0.999, dim),
                proptest::collection::vec(-1.0f64..1.0, dim),
                proptest::collection::vec([-2.0f64..2.0, -2.0f64..2.0], dim),
                [0.1f64..8.0, 0.1f64..8.0],
                [0.0f64..6.3, 0.0f64..6.3],
            )
                .prop_map(move |(frac, dir, amp, omega, phase)| Case {
                    dim,
                    class,
                    h,
                    frac,
                    dir,
                    amp: amp.into_iter().map(|a| [a[0] * h, a[1] * h]).collect(),
                    omega,
                    phase,
                    dt,
                    tau,
                    steps,
                })
        })
}

/// The constraint and the initial error of a case, inside (or outside, for keep-out) its margin.
fn setup(c: &Case) -> (Constraint, Vec<f64>) {
    let h = c.h;
    let norm = c.dir.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-9);
    let unit: Vec<f64> = c
        .dir
        .iter()
        .map(|v| if norm > 1e-6 { v / norm } else { 1.0 })
        .collect();
    let sign = |v: f64| if v >= 0.0 { 1.0 } else { -1.0 };
    match c.class {
        0 => (
            Constraint::within(h),
            unit.iter().map(|u| u * c.frac[0] * h).collect(),
        ),
        1 => (
            Constraint {
                condition: Condition::StayOutside(Margin::Constant(h)),
                form: Form::Vector,
            },
            unit.iter().map(|u| u * (1.001 + 2.0 * c.frac[0]) * h).collect(),
        ),
        2 => (
            Constraint {
                condition: Condition::StayWithin(Margin::Constant(h)),
                form: Form::PerCoordinate,
            },
            c.frac.iter().zip(&c.dir).map(|(f, d)| sign(*d) * f * h).collect(),
        ),
        3 => (
            Constraint {
                condition: Condition::StayOutside(Margin::Constant(h)),
                form: Form::PerCoordinate,
            },
            c.frac
                .iter()
                .zip(&c.dir)
                .map(|(f, d)| sign(*d) * (1.001 + f) * h)
                .collect(),
        ),
        4 => {
            // Asymmetric band: lower = −h, upper = 0.4 h.
            let (lo, hi) = (-h, 0.4 * h);
            (
                Constraint {
                    condition: Condition::Band {
                        lower: Margin::Constant(lo),
                        upper: Margin::Constant(hi),
                    },
                    form: Form::PerCoordinate,
                },
                c.frac
                    .iter()
                    .zip(&c.dir)
                    .map(|(f, d)| if *d >= 0.0 { f * hi } else { f * lo })
                    .collect(),
            )
        }
        _ => {
            // Outside the band [0.3 h, h]: the error starts either above h (keep-out side) or
            // below 0.3 h (a one-sided bound that contains zero).
            let (lo, hi) = (0.3 * h, h);
            (
                Constraint {
                    condition: Condition::OutsideBand {
                        lower: Margin::Constant(lo),
                        upper: Margin::Constant(hi),
                    },
                    form: Form::PerCoordinate,
                },
                c.frac
                    .iter()
                    .zip(&c.dir)
                    .map(|(f, d)| {
                        if *d >= 0.0 {
                            hi * (1.001 + f)
                        } else {
                            lo - (1.0 + 3.0 * f) * h
                        }
                    })
                    .collect(),
            )
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10_000, ..ProptestConfig::default() })]

    /// 0 violations and no NaN over random smooth references, margins, initial errors, step
    /// sizes and constraint classes.
    #[test]
    fn the_margin_holds_for_any_step(c in case()) {
        let dmp = dmp(c.dim);
        let (constraint, e0) = setup(&c);
        let plan = Rollout { tau: c.tau, dt: c.dt, duration: c.dt * c.steps as f64, ..dmp.plan(c.dt) };
        let base: Vec<f64> = plan.start.iter().zip(&e0).map(|(s, e)| s + e).collect();
        let mut reference = Wavy { base, amp: c.amp.clone(), omega: c.omega, phase: c.phase };
        let mut ws = BlfWorkspace::new(&dmp);
        let out = constrained_rollout(&dmp, &plan, &constraint, &mut reference, &BlfGains::default(), &mut ws)
            .expect("a start inside the margin is accepted");
        let tr = &out.trajectory;
        prop_assert_eq!(tr.len(), c.steps + 1);
        prop_assert!(tr.positions.iter().chain(&tr.velocities).chain(&tr.accelerations).all(|v| v.is_finite()));
        for k in 0..tr.len() {
            prop_assert!(out.constrained[k]);
            let e: Vec<f64> = (0..c.dim).map(|q| out.reference[k * c.dim + q] - tr.position(k)[q]).collect();
            prop_assert!(
                satisfied(&constraint.condition, constraint.form, &e, tr.times[k], &e0),
                "sample {} at t = {}: e = {:?}", k, tr.times[k], e
            );
        }
        prop_assert_eq!(out.violations, 0);
    }
}

/// A reference that glides from `p0` to `g` (minimum jerk over `t_ref`) and stays there.
struct Glide {
    p0: Vec<f64>,
    g: Vec<f64>,
    t_ref: f64,
}

impl Reference for Glide {
    fn dim(&self) -> usize {
        self.g.len()
    }
    fn sample(&mut self, t: f64, _s: &DmpState, out: &mut RefSample) -> bool {
        let u = (t / self.t_ref).clamp(0.0, 1.0);
        let (s, sd, sdd) = (
            10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5),
            (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / self.t_ref,
            (60.0 * u - 180.0 * u.powi(2) + 120.0 * u.powi(3)) / (self.t_ref * self.t_ref),
        );
        for q in 0..self.g.len() {
            let d = self.g[q] - self.p0[q];
            out.pos[q] = self.p0[q] + d * s;
            out.vel[q] = d * sd;
            out.acc[q] = d * sdd;
        }
        true
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Assumption 1: when the referring path converges to the goal at rest, so does x.
    #[test]
    fn converges_to_the_goal_when_the_reference_does(
        dim in 1usize..=3, h in 0.01f64..1.0, frac in 0.0f64..0.99, dt in 0.002f64..0.2, tau in 0.5f64..2.0
    ) {
        let dmp = dmp(dim);
        let g: Vec<f64> = (0..dim).map(|q| 1.0 - 0.3 * q as f64).collect();
        let plan = Rollout { tau, dt, duration: 6.0, goal: g.clone(), ..dmp.plan(dt) };
        let p0: Vec<f64> = plan.start.iter().map(|s| s + frac * h / (dim as f64).sqrt()).collect();
        let mut reference = Glide { p0, g: g.clone(), t_ref: 1.0 };
        let mut ws = BlfWorkspace::new(&dmp);
        let out = constrained_rollout(&dmp, &plan, &Constraint::within(h), &mut reference, &BlfGains::default(), &mut ws).unwrap();
        let last = out.trajectory.position(out.trajectory.len() - 1);
        // 5 s after the reference stops, e has decayed like exp(−(k_z/d_z) t) = exp(−30): ~1e-13 h.
        for q in 0..dim {
            prop_assert!((last[q] - g[q]).abs() < 1e-9, "{:?} vs {:?}", last, g);
        }
    }
}

#[test]
fn exact_integrator_agrees_with_eq_14_integrated_directly() {
    // Eq. (14) integrated with Δu from `delta_u` as the coupling, at a step 1000× finer, must
    // match the error-space integrator at the coarse samples. The fine integration holds Δu
    // over each step (first order), so agreement is O(dt_fine) ~ 1e-5 of the motion.
    for outside in [false, true] {
        let dmp = dmp(2);
        let (h, dt, fine) = (0.2, 0.01, 1000);
        let plan = Rollout {
            duration: 1.0,
            ..dmp.plan(dt)
        };
        let e0 = if outside { [0.25, 0.1] } else { [0.1, -0.05] };
        let base: Vec<f64> = plan.start.iter().zip(e0).map(|(s, e)| s + e).collect();
        let mut reference = Wavy {
            base,
            amp: vec![[0.1, 0.05], [-0.08, 0.03]],
            omega: [2.0, 5.0],
            phase: [0.3, 1.1],
        };
        let constraint = Constraint {
            condition: if outside {
                Condition::StayOutside(Margin::Constant(h))
            } else {
                Condition::StayWithin(Margin::Constant(h))
            },
            form: Form::Vector,
        };
        let gains = BlfGains::default();
        let mut ws = BlfWorkspace::new(&dmp);
        let exact = constrained_rollout(&dmp, &plan, &constraint, &mut reference, &gains, &mut ws).unwrap();

        let mut state = DmpState::new(&dmp, &plan);
        let mut rws = RolloutWorkspace::new(&dmp);
        let mut sample = RefSample::new(2);
        let mut du = vec![0.0; 2];
        let mut f = vec![0.0; 2];
        let mut psi = vec![0.0; dmp.basis.len()];
        let mut worst: f64 = 0.0;
        for k in 0..exact.trajectory.len() {
            for q in 0..2 {
                worst = worst.max((state.x[q] - exact.trajectory.position(k)[q]).abs());
            }
            if k + 1 == exact.trajectory.len() {
                break;
            }
            for _ in 0..fine {
                reference.sample(state.t, &state, &mut sample);
                let range = dmp.basis.normalised(state.s, &mut psi);
                dmp.forcing(state.s, &psi, range, &plan.start, &plan.goal, &mut f);
                delta_u(&dmp, &state, &sample, outside, (h, 0.0, 0.0), &gains, &f, &mut du);
                dmp.step(&mut state, dt / fine as f64, Some(&du), &mut rws);
            }
        }
        assert!(worst < 2e-4, "outside = {outside}: worst difference {worst}");
    }
}

#[test]
fn a_start_outside_the_margin_is_an_error_not_a_nan() {
    let dmp = dmp(2);
    let plan = dmp.plan(0.01);
    let mut reference = ConstantReference {
        point: vec![plan.start[0] + 0.3, plan.start[1]],
        active: vec![(0.0, 1.0)],
    };
    let mut ws = BlfWorkspace::new(&dmp);
    let e = constrained_rollout(
        &dmp,
        &plan,
        &Constraint::within(0.2),
        &mut reference,
        &BlfGains::default(),
        &mut ws,
    )
    .expect_err("0.3 > 0.2");
    assert!(matches!(e, BlfError::StartOutsideMargin { .. }), "{e}");
    assert!(e.to_string().contains("outside the margin"));
}

#[test]
fn a_shrinking_margin_on_a_segment_is_kept() {
    // Margin from 0.3 down to 0.05 over the active segment [0.2, 0.8] s; the reference is the
    // plain rollout shifted by 0.1 (inside at activation, outside later if not corrected).
    let dmp = dmp(2);
    let plan = Rollout {
        duration: 1.2,
        ..dmp.plan(0.01)
    };
    let plain = dmp.rollout(&plan).unwrap();
    let shifted: Vec<f64> = plain
        .positions
        .iter()
        .enumerate()
        .map(|(i, v)| v + if i % 2 == 0 { 0.1 } else { 0.0 })
        .collect();
    let path = CubicSpline::new(&plain.times, &shifted, 2, &SplineEnds::Natural).unwrap();
    let profile = CubicSpline::new(
        &[0.0, 0.2, 0.8, 1.2],
        &[0.3, 0.3, 0.05, 0.05],
        1,
        &SplineEnds::Natural,
    )
    .unwrap();
    let constraint = Constraint {
        condition: Condition::StayWithin(Margin::Profile(profile.clone())),
        form: Form::Vector,
    };
    let mut reference = PathReference {
        path,
        active: vec![(0.2, 0.8)],
    };
    let mut ws = BlfWorkspace::new(&dmp);
    let out = constrained_rollout(
        &dmp,
        &plan,
        &constraint,
        &mut reference,
        &BlfGains::default(),
        &mut ws,
    )
    .unwrap();
    let (mut p, mut v, mut a) = ([0.0], [0.0], [0.0]);
    let mut n_active = 0;
    for k in 0..out.trajectory.len() {
        let t = out.trajectory.times[k];
        assert_eq!(
            out.constrained[k],
            (0.2 - 1e-9..=0.8 + 1e-9).contains(&t),
            "t = {t}"
        );
        if out.constrained[k] {
            n_active += 1;
            profile.eval(t, &mut p, &mut v, &mut a);
            let e: f64 = (0..2)
                .map(|q| (out.reference[k * 2 + q] - out.trajectory.position(k)[q]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(e < p[0], "t = {t}: |e| = {e} ≥ h = {}", p[0]);
        }
    }
    assert_eq!(n_active, 61);
    // Before activation the rollout is the plain DMP, to the last digit.
    for k in 0..20 {
        assert_eq!(out.trajectory.position(k), plain.position(k));
    }
}
