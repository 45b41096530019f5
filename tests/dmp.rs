//! DMP learning and rollout against independent references: hand-derived solutions,
//! the demonstrations themselves, exact finite-difference cases.

use bimanual::dmp::{Demo, Dmp, DmpError, DmpSettings, Rollout};
use bimanual::numeric::differentiate;

/// Minimum-jerk profile from a to b over [0, T].
fn min_jerk(a: f64, b: f64, t: f64, big_t: f64) -> f64 {
    let u = (t / big_t).clamp(0.0, 1.0);
    a + (b - a) * (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5))
}

fn demo_3d(n: usize, big_t: f64) -> (Vec<f64>, Vec<f64>) {
    let times: Vec<f64> = (0..n).map(|k| big_t * k as f64 / (n - 1) as f64).collect();
    let mut pos = Vec::new();
    for &t in &times {
        // A reach with a bump in y: not a straight line, so the forcing term has work to do.
        pos.push(min_jerk(0.1, 0.5, t, big_t));
        pos.push(0.2 + 0.15 * (std::f64::consts::PI * t / big_t).sin().powi(2));
        pos.push(min_jerk(1.0, 0.8, t, big_t));
    }
    (times, pos)
}

#[test]
fn three_point_differences_are_exact_for_quadratics_on_uneven_times() {
    let times = [0.0, 0.1, 0.25, 0.3, 0.7, 1.0];
    let f = |t: f64| 3.0 * t * t - 2.0 * t + 0.5;
    let vals: Vec<f64> = times.iter().map(|&t| f(t)).collect();
    let mut d = vec![0.0; 6];
    differentiate(&times, &vals, 1, &mut d);
    for (k, &t) in times.iter().enumerate() {
        // Three-point Lagrange differences are exact on parabolas, ends included.
        assert!((d[k] - (6.0 * t - 2.0)).abs() < 1e-12, "at {t}: {}", d[k]);
    }
}

#[test]
fn zero_forcing_rollout_is_the_critically_damped_solution() {
    // With all weights 0, τ²ẍ = α β (g − x) − α τ ẋ, β = α/4: x = g + (x0 − g)(1 + ωt)e^{−ωt},
    // ω = α/(2τ). The step integrator is exact for the linear part: agreement to round-off.
    let (times, pos) = demo_3d(50, 1.0);
    let mut dmp = Dmp::learn(
        &[Demo {
            times: &times,
            positions: &pos,
            weights: None,
        }],
        3,
        DmpSettings::default(),
    )
    .unwrap();
    dmp.weights.iter_mut().for_each(|w| *w = 0.0);
    let plan = Rollout {
        start: vec![0.3, -0.2, 1.0],
        goal: vec![0.0, 0.4, 1.0],
        tau: 1.7,
        dt: 0.013,
        duration: 2.0,
    };
    let tr = dmp.rollout(&plan).unwrap();
    let w = 25.0 / (2.0 * 1.7);
    for k in 0..tr.len() {
        let t = tr.times[k];
        for q in 0..3 {
            let x0 = plan.start[q];
            let g = plan.goal[q];
            let exact = g + (x0 - g) * (1.0 + w * t) * (-w * t).exp();
            let exact_v = (x0 - g) * (-w * w * t) * (-w * t).exp();
            assert!((tr.position(k)[q] - exact).abs() < 1e-12, "t {t} q {q}");
            assert!((tr.velocity(k)[q] - exact_v).abs() < 1e-10, "t {t} q {q}");
        }
    }
}

#[test]
fn learned_dmp_reproduces_its_demonstration() {
    let (times, pos) = demo_3d(200, 2.0);
    let demo = Demo {
        times: &times,
        positions: &pos,
        weights: None,
    };
    let dmp = Dmp::learn(&[demo], 3, DmpSettings::default()).unwrap();
    assert!((dmp.tau - 2.0).abs() < 1e-12);
    let tr = dmp.rollout(&dmp.plan(times[1])).unwrap();
    assert_eq!(tr.len(), 200);
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        for q in 0..3 {
            worst = worst.max((tr.position(k)[q] - pos[k * 3 + q]).abs());
        }
    }
    // 50 Gaussians over a 0.4 m reach: the fit error is far below a millimetre.
    assert!(worst < 1e-3, "worst deviation {worst}");
    // The paper's γ = 0.7 leaves half of the phase at the end of the demonstration.
    assert!((dmp.final_phase() - (-0.7f64).exp()).abs() < 1e-15);
}

#[test]
fn demonstrations_of_different_lengths_share_one_shape() {
    // The same motion demonstrated in 1 s (60 samples) and in 1.6 s (150 samples): in phase
    // the forcing terms coincide, so the DMP learned from both reproduces each at its own τ.
    let (t1, p1) = demo_3d(60, 1.0);
    let (t2, p2) = demo_3d(150, 1.6);
    let demos = [
        Demo {
            times: &t1,
            positions: &p1,
            weights: None,
        },
        Demo {
            times: &t2,
            positions: &p2,
            weights: None,
        },
    ];
    let dmp = Dmp::learn(&demos, 3, DmpSettings::default()).unwrap();
    assert!((dmp.tau - 1.3).abs() < 1e-12, "mean duration");
    for (times, pos, tau) in [(&t1, &p1, 1.0), (&t2, &p2, 1.6)] {
        let plan = Rollout {
            tau,
            duration: tau,
            dt: times[1] - times[0],
            ..dmp.plan(0.01)
        };
        let tr = dmp.rollout(&plan).unwrap();
        for k in (0..times.len()).step_by(7) {
            for q in 0..3 {
                assert!((tr.position(k)[q] - pos[k * 3 + q]).abs() < 2e-3, "τ {tau} k {k}");
            }
        }
    }
}

#[test]
fn generalises_to_a_new_goal_and_serialises_exactly() {
    let (times, pos) = demo_3d(100, 1.0);
    let demo = Demo {
        times: &times,
        positions: &pos,
        weights: None,
    };
    // γ chosen so that the phase is 0.01 when the demonstration ends: the forcing term is
    // gone by then and the new goal is reached exactly. (With the paper's γ = 0.7 half of the
    // phase is left at t = τ and the forcing term fades only slowly afterwards.)
    let settings = DmpSettings::default().with_final_phase(0.01);
    assert!((settings.gamma - 100f64.ln()).abs() < 1e-15);
    let dmp = Dmp::learn(&[demo], 3, settings).unwrap();
    let plan = Rollout {
        goal: vec![0.7, 0.1, 0.6],
        duration: 5.0,
        ..dmp.plan(0.01)
    };
    let tr = dmp.rollout(&plan).unwrap();
    let last = tr.position(tr.len() - 1);
    for q in 0..3 {
        // At 5τ the phase is 1e-10: the residual f(s)/(α_z β_z) is ~1e-10 m times the weights'
        // scale, and the spring–damper has settled.
        assert!(
            (last[q] - plan.goal[q]).abs() < 1e-8,
            "q {q}: {} vs {}",
            last[q],
            plan.goal[q]
        );
    }
    let json = serde_json::to_string(&dmp).unwrap();
    let back: Dmp = serde_json::from_str(&json).unwrap();
    assert_eq!(back, dmp);
    assert_eq!(
        back.rollout(&plan).unwrap(),
        tr,
        "identical rollouts after a JSON round trip"
    );
}

#[test]
fn bad_demonstrations_are_errors() {
    let s = DmpSettings::default();
    let t = [0.0, 0.1];
    let p = [0.0, 1.0];
    let d = Demo {
        times: &t,
        positions: &p,
        weights: None,
    };
    assert!(matches!(Dmp::learn(&[d], 1, s), Err(DmpError::TooShort { .. })));
    assert!(matches!(Dmp::learn(&[], 1, s), Err(DmpError::NoDemonstration)));
    let t = [0.0, 0.1, 0.2];
    let p = [0.0, f64::NAN, 1.0];
    let d = Demo {
        times: &t,
        positions: &p,
        weights: None,
    };
    assert!(matches!(
        Dmp::learn(&[d], 1, s),
        Err(DmpError::NonFinite { sample: 1, .. })
    ));
    let t = [0.0, 0.2, 0.2];
    let p = [0.0, 0.5, 1.0];
    let d = Demo {
        times: &t,
        positions: &p,
        weights: None,
    };
    assert!(matches!(
        Dmp::learn(&[d], 1, s),
        Err(DmpError::Time { sample: 2, .. })
    ));
    let bad = DmpSettings { alpha_z: -1.0, ..s };
    assert!(matches!(
        bad.validate(),
        Err(DmpError::Setting { name: "alpha_z", .. })
    ));
}

/// The regression's weights the textbook way, from eqs. 3–4 written out: three-point
/// differences by their Lagrange formula, the phase and every basis function with `f64::exp`
/// (no window, no shift), then `w_i = Σ c φ_i ξ f_tar / Σ c φ_i ξ²` over all samples of all
/// demonstrations.
fn textbook_weights(demos: &[Demo<'_>], dim: usize, s: DmpSettings) -> Vec<f64> {
    let nb = s.n_basis;
    let centres: Vec<f64> = (0..nb)
        .map(|i| (-s.gamma * i as f64 / (nb - 1) as f64).exp())
        .collect();
    let widths: Vec<f64> = (0..nb)
        .map(|i| {
            let j = i.min(nb - 2);
            1.0 / (centres[j + 1] - centres[j]).powi(2)
        })
        .collect();
    let derivative = |t: &[f64], v: &[f64], k: usize, q: usize| {
        let n = t.len();
        let (a, b, c) = if k == 0 {
            (0, 1, 2)
        } else if k == n - 1 {
            (n - 3, n - 2, n - 1)
        } else {
            (k - 1, k, k + 1)
        };
        let (ta, tb, tc, tk) = (t[a], t[b], t[c], t[k]);
        let la = ((tk - tb) + (tk - tc)) / ((ta - tb) * (ta - tc));
        let lb = ((tk - ta) + (tk - tc)) / ((tb - ta) * (tb - tc));
        let lc = ((tk - ta) + (tk - tb)) / ((tc - ta) * (tc - tb));
        la * v[a * dim + q] + lb * v[b * dim + q] + lc * v[c * dim + q]
    };
    let (mut num, mut den) = (vec![0.0; nb * dim], vec![0.0; nb * dim]);
    for d in demos {
        let n = d.times.len();
        let tau = d.times[n - 1] - d.times[0];
        let vel: Vec<f64> = (0..n * dim)
            .map(|i| derivative(d.times, d.positions, i / dim, i % dim))
            .collect();
        for k in 0..n {
            let phase = (-s.gamma * (d.times[k] - d.times[0]) / tau).exp();
            let c = d.weights.map_or(1.0, |w| w[k]);
            for q in 0..dim {
                let (x0, g) = (d.positions[q], d.positions[(n - 1) * dim + q]);
                let x = d.positions[k * dim + q];
                let acc = derivative(d.times, &vel, k, q);
                let f_tar = tau * tau * acc - s.alpha_z * (s.beta_z * (g - x) - tau * vel[k * dim + q]);
                let xi = if s.scale_forcing { phase * (g - x0) } else { phase };
                for i in 0..nb {
                    let phi = (-widths[i] * (phase - centres[i]).powi(2)).exp();
                    num[i * dim + q] += c * phi * xi * f_tar;
                    den[i * dim + q] += c * phi * xi * xi;
                }
            }
        }
    }
    num.iter().zip(&den).map(|(n, d)| n / d).collect()
}

#[test]
fn learned_weights_are_the_textbook_regression() {
    // Two demonstrations of different lengths on uneven times, with confidences; 3 and 27
    // dimensions (the short-row and the long-row loops of the regression), with and without
    // the forcing term scaled by the goal offset.
    for dim in [3, 27] {
        let n = 157;
        let times: Vec<f64> = (0..n).map(|k| (k as f64 * 0.011).powf(1.07)).collect();
        let pos: Vec<f64> = (0..n * dim)
            .map(|i| {
                let (k, q) = ((i / dim) as f64, (i % dim) as f64);
                0.3 * (0.02 * k + 0.4 * q).sin() + 0.002 * k * (1.0 + q)
            })
            .collect();
        let conf: Vec<f64> = (0..n)
            .map(|k| 0.4 + 0.6 * (0.05 * k as f64).cos().abs())
            .collect();
        // The paper's settings, and a fast-decaying phase with few basis functions (the
        // obstacle experiments' γ = −ln 0.01 with 12 Gaussians), where the activations of
        // centres far apart in index still matter.
        let settings = [
            DmpSettings {
                n_basis: 40,
                ..DmpSettings::default()
            },
            DmpSettings {
                n_basis: 12,
                ..DmpSettings::default()
            }
            .with_final_phase(0.01),
        ];
        for (scale_forcing, base) in [false, true]
            .into_iter()
            .flat_map(|f| settings.iter().map(move |s| (f, *s)))
        {
            let demos = [
                Demo {
                    times: &times,
                    positions: &pos,
                    weights: Some(&conf),
                },
                Demo {
                    times: &times[..120],
                    positions: &pos[..120 * dim],
                    weights: None,
                },
            ];
            let s = DmpSettings {
                scale_forcing,
                ..base
            };
            let learned = Dmp::learn(&demos, dim, s).unwrap();
            let reference = textbook_weights(&demos, dim, s);
            // The crate's exponentials are within 2 ulp of f64::exp and it leaves out
            // activations below e^-40 of their basis' peak; sums of a few hundred such terms agree to
            // ~1e-14 relative. 1e-11 of the largest weight leaves room for the cancellation
            // in f_tar, and is far below any difference a wrong formula or index would make.
            let big = reference.iter().fold(0.0f64, |m, w| m.max(w.abs()));
            for (i, (a, b)) in learned.weights.iter().zip(&reference).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-11 * big,
                    "dim {dim}, {} basis, γ {}, scaled {scale_forcing}, weight {i}: {a} vs {b}",
                    s.n_basis,
                    s.gamma
                );
            }
        }
    }
}
