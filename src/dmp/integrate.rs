//! Exact first-order-hold discretisation of the transformation system.
//!
//! Per dimension, with `y = x − g`: `ẏ = v/τ`, `v̇ = (−α_z β_z y − α_z v)/τ + u`, where the
//! input `u = f/τ + c` varies linearly over the step from its value at the step's start to
//! its value at the end (the forcing term is known at both: the phase is). The step is then
//! `[y, v]' = Φ [y, v] + Γ₀ u₀ + Γ₁ (u₁ − u₀)` with `Γ₀ = ∫₀^dt e^{Aσ} dσ B` and
//! `Γ₁ = ∫₀^dt e^{A(dt−σ)} B σ/dt dσ`: exact for the linear part and second-order in the
//! forcing term's curvature. `Φ = exp(A dt)` is computed in closed form for
//! the 2 × 2 matrix `A` (Cayley–Hamilton: `exp(At) = e^{μt}(cosh(ωt) I + sinh(ωt)/ω (A − μI))`,
//! `μ = tr A/2`, `ω² = μ² − det A`, with the trigonometric form when `ω² < 0` and the series
//! near `ω = 0`, which covers the critically damped default). The input responses are
//! `Γ₀ = A⁻¹(Φ − I)B` and `Γ₁ = A⁻¹(Γ₀ − dt B)/dt` (`det A = α_z β_z/τ² > 0`), or their Taylor
//! series `Σ A^k dt^{k+1}/(k+1)! B` and `Σ A^k dt^{k+1}/(k+2)! B` when `‖A‖ dt < 0.25`, where
//! the closed forms would cancel digits.

use crate::dmp::{DmpSettings, DmpState};
use crate::Real;

/// `Φ` and `Γ` of one step size and `τ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMatrices {
    /// Step (s).
    pub dt: Real,
    /// Temporal scaling.
    pub tau: Real,
    phi: [[Real; 2]; 2],
    gam: [Real; 2],
    gam1: [Real; 2],
    gamma: Real,
}

impl StepMatrices {
    /// For `settings`, `τ` and `dt`.
    pub fn new(settings: &DmpSettings, tau: Real, dt: Real) -> Self {
        let (a, b) = (settings.alpha_z, settings.beta_z);
        let m = [[0.0, 1.0 / tau], [-a * b / tau, -a / tau]];
        let mu = 0.5 * (m[0][0] + m[1][1]);
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let w2 = mu * mu - det;
        let (c, sh) = {
            let x2 = w2 * dt * dt;
            if x2.abs() < 1e-8 {
                // cosh(ωt) and sinh(ωt)/ω by their series in (ωt)², to O((ωt)^6).
                (
                    1.0 + x2 / 2.0 + x2 * x2 / 24.0,
                    dt * (1.0 + x2 / 6.0 + x2 * x2 / 120.0),
                )
            } else if w2 > 0.0 {
                let w = w2.sqrt();
                ((w * dt).cosh(), (w * dt).sinh() / w)
            } else {
                let w = (-w2).sqrt();
                ((w * dt).cos(), (w * dt).sin() / w)
            }
        };
        let e = (mu * dt).exp();
        let phi = [
            [e * (c + sh * (m[0][0] - mu)), e * sh * m[0][1]],
            [e * sh * m[1][0], e * (c + sh * (m[1][1] - mu))],
        ];
        // A⁻¹ = [[m11, −m01], [−m10, m00]] / det.
        let inv = |v: [Real; 2]| {
            [
                (m[1][1] * v[0] - m[0][1] * v[1]) / det,
                (-m[1][0] * v[0] + m[0][0] * v[1]) / det,
            ]
        };
        let norm = m.iter().flatten().map(|v| v.abs()).fold(0.0, Real::max) * 2.0;
        let (gam, gam1) = if norm * dt < 0.25 {
            // Σ_k A^k B dt^{k+1}/(k+1)! and /(k+2)!; 30 terms reach far below round-off.
            let (mut term, mut g0, mut g1) = ([0.0, 1.0], [0.0; 2], [0.0; 2]);
            let mut fact = 1.0; // k!
            let mut dtp = dt; // dt^{k+1}
            for k in 0..30 {
                let c0 = dtp / (fact * (k + 1) as Real);
                let c1 = c0 / (k + 2) as Real;
                for r in 0..2 {
                    g0[r] += c0 * term[r];
                    g1[r] += c1 * term[r];
                }
                term = [
                    m[0][0] * term[0] + m[0][1] * term[1],
                    m[1][0] * term[0] + m[1][1] * term[1],
                ];
                fact *= (k + 1) as Real;
                dtp *= dt;
            }
            (g0, g1)
        } else {
            let g0 = inv([phi[0][1], phi[1][1] - 1.0]);
            let g1 = inv([g0[0], g0[1] - dt]);
            (g0, [g1[0] / dt, g1[1] / dt])
        };
        Self {
            dt,
            tau,
            phi,
            gam,
            gam1,
            gamma: settings.gamma,
        }
    }

    /// Advances `state` by `dt` with the forcing term going linearly from `f0` (at the step's
    /// start) to `f1` (at its end) and an optional coupling acceleration held over the step;
    /// the phase is advanced exactly.
    pub fn advance(
        &self,
        state: &mut DmpState,
        goal: &[Real],
        f0: &[Real],
        f1: &[Real],
        coupling: Option<&[Real]>,
    ) {
        for q in 0..state.x.len() {
            let y = state.x[q] - goal[q];
            let v = state.v[q];
            let c = coupling.map_or(0.0, |c| c[q]);
            let u0 = f0[q] / self.tau + c;
            let du = (f1[q] - f0[q]) / self.tau;
            state.x[q] =
                goal[q] + self.phi[0][0] * y + self.phi[0][1] * v + self.gam[0] * u0 + self.gam1[0] * du;
            state.v[q] = self.phi[1][0] * y + self.phi[1][1] * v + self.gam[1] * u0 + self.gam1[1] * du;
        }
        state.s *= (-self.gamma * self.dt / self.tau).exp();
        state.t += self.dt;
    }

    /// `Φ` (for tests).
    pub fn phi(&self) -> [[Real; 2]; 2] {
        self.phi
    }

    /// `Γ₀` (for tests).
    pub fn gamma_input(&self) -> [Real; 2] {
        self.gam
    }

    /// `Γ₁` (for tests).
    pub fn gamma_ramp(&self) -> [Real; 2] {
        self.gam1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ against a brute-force Taylor series of exp(A dt) (60 terms, converged to round-off
    /// for ‖A dt‖ ≤ 3), for critically damped, under- and over-damped settings.
    #[test]
    fn closed_form_matches_series() {
        for (alpha, beta, tau, dt) in [
            (25.0, 6.25, 1.3, 0.01),
            (25.0, 6.25, 1.3, 0.001),
            (25.0, 20.0, 0.7, 0.05),
            (25.0, 2.0, 2.0, 0.1),
        ] {
            let s = DmpSettings {
                alpha_z: alpha,
                beta_z: beta,
                ..DmpSettings::default()
            };
            let m = StepMatrices::new(&s, tau, dt);
            let a = [[0.0, dt / tau], [-alpha * beta * dt / tau, -alpha * dt / tau]];
            let mut term = [[1.0, 0.0], [0.0, 1.0]];
            let mut sum = term;
            let mut int = [[dt, 0.0], [0.0, dt]]; // ∫ exp(As) ds = dt Σ (A dt)^k/(k+1)!
            let mut ramp = [[dt / 2.0, 0.0], [0.0, dt / 2.0]]; // dt Σ (A dt)^k/(k+2)!
            for k in 1..60 {
                let t = [
                    [
                        (term[0][0] * a[0][0] + term[0][1] * a[1][0]) / k as Real,
                        (term[0][0] * a[0][1] + term[0][1] * a[1][1]) / k as Real,
                    ],
                    [
                        (term[1][0] * a[0][0] + term[1][1] * a[1][0]) / k as Real,
                        (term[1][0] * a[0][1] + term[1][1] * a[1][1]) / k as Real,
                    ],
                ];
                term = t;
                for r in 0..2 {
                    for c in 0..2 {
                        sum[r][c] += term[r][c];
                        int[r][c] += dt * term[r][c] / (k + 1) as Real;
                        ramp[r][c] += dt * term[r][c] / ((k + 1) * (k + 2)) as Real;
                    }
                }
            }
            let phi = m.phi();
            let g = m.gamma_input();
            for r in 0..2 {
                for c in 0..2 {
                    assert!(
                        (phi[r][c] - sum[r][c]).abs() < 1e-12,
                        "Φ[{r}][{c}] {alpha} {beta}"
                    );
                }
                // Γ₀ = ∫ exp(As) ds · [0, 1]ᵀ, Γ₁ the ramp response.
                assert!((g[r] - int[r][1]).abs() < 1e-12, "Γ₀[{r}]");
                assert!((m.gamma_ramp()[r] - ramp[r][1]).abs() < 1e-12, "Γ₁[{r}]");
            }
        }
    }
}
