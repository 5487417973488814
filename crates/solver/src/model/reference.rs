//! Reference problems with known answers, used to test the integrators and the analysis.
//!
//! - [`Lorenz`]: the Lorenz system (unforced, chaotic at the classic parameters; constant
//!   divergence `−(σ + 1 + β)`).
//! - [`Duffing`]: the forced Duffing oscillator `x'' + δx' + αx + βx³ = γ cos ωt`.
//! - [`LinearOscillator`]: `x'' + 2ζω₀x' + ω₀²x = F cos Ωt`, with closed-form solutions and
//!   Lyapunov exponents; negative `ζ` gives an unstable (growing) oscillator.
//!
//! All have analytic Jacobians; none has switching surfaces or a gear mesh.

use super::Model;

/// The Lorenz system `x' = σ(y − x)`, `y' = x(ρ − z) − y`, `z' = xy − βz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lorenz {
    pub sigma: f64,
    pub rho: f64,
    pub beta: f64,
}

impl Lorenz {
    /// σ = 10, ρ = 28, β = 8/3.
    pub fn classic() -> Self {
        Lorenz {
            sigma: 10.0,
            rho: 28.0,
            beta: 8.0 / 3.0,
        }
    }
}

impl Model for Lorenz {
    fn dim(&self) -> usize {
        3
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = self.sigma * (y[1] - y[0]);
        dydt[1] = y[0] * (self.rho - y[2]) - y[1];
        dydt[2] = y[0] * y[1] - self.beta * y[2];
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        jac[..9].copy_from_slice(&[
            -self.sigma,
            self.sigma,
            0.0,
            self.rho - y[2],
            -1.0,
            -y[0],
            y[1],
            y[0],
            -self.beta,
        ]);
        true
    }
}

/// The forced Duffing oscillator `x'' + δx' + αx + βx³ = γ cos ωt`, state `(x, x')`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Duffing {
    pub delta: f64,
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
    pub omega: f64,
}

impl Duffing {
    /// The double-well oscillator `x'' + 0.3x' − x + x³ = γ cos 1.2t` (Jordan & Smith,
    /// *Nonlinear Ordinary Differential Equations*, 4th ed., ch. 13).
    pub fn jordan_smith(gamma: f64) -> Self {
        Duffing {
            delta: 0.3,
            alpha: -1.0,
            beta: 1.0,
            gamma,
            omega: 1.2,
        }
    }
}

impl Model for Duffing {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        let x = y[0];
        dydt[0] = y[1];
        dydt[1] = self.gamma * (self.omega * t).cos()
            - self.delta * y[1]
            - self.alpha * x
            - self.beta * x * x * x;
    }
    fn jacobian(&self, _t: f64, y: &[f64], jac: &mut [f64]) -> bool {
        jac[0] = 0.0;
        jac[1] = 1.0;
        jac[2] = -self.alpha - 3.0 * self.beta * y[0] * y[0];
        jac[3] = -self.delta;
        true
    }
    fn forcing_period(&self) -> Option<f64> {
        (self.omega != 0.0).then(|| std::f64::consts::TAU / self.omega.abs())
    }
}

/// `x'' + 2ζω₀x' + ω₀²x = F cos Ωt`, state `(x, x')`. Unforced when `F = 0` or `Ω = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearOscillator {
    pub zeta: f64,
    pub omega0: f64,
    pub force: f64,
    pub omega: f64,
}

impl LinearOscillator {
    /// The free oscillator `x'' + 2ζω₀x' + ω₀²x = 0`.
    pub fn free(zeta: f64, omega0: f64) -> Self {
        LinearOscillator {
            zeta,
            omega0,
            force: 0.0,
            omega: 0.0,
        }
    }

    /// Steady-state amplitude of the forced response, `F / √((ω₀² − Ω²)² + (2ζω₀Ω)²)`.
    pub fn steady_amplitude(&self) -> f64 {
        let w0 = self.omega0 * self.omega0;
        let w = self.omega * self.omega;
        self.force.abs()
            / ((w0 - w).powi(2) + (2.0 * self.zeta * self.omega0 * self.omega).powi(2)).sqrt()
    }

    /// The two Lyapunov exponents (descending): the real parts of the eigenvalues
    /// `−ζω₀ ± ω₀√(ζ² − 1)`.
    pub fn exponents(&self) -> [f64; 2] {
        let base = -self.zeta * self.omega0;
        let disc = self.zeta * self.zeta - 1.0;
        if disc > 0.0 {
            let s = self.omega0.abs() * disc.sqrt();
            [base + s, base - s]
        } else {
            [base, base]
        }
    }
}

impl Model for LinearOscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        dydt[0] = y[1];
        dydt[1] = self.force * (self.omega * t).cos()
            - 2.0 * self.zeta * self.omega0 * y[1]
            - self.omega0 * self.omega0 * y[0];
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) -> bool {
        jac[0] = 0.0;
        jac[1] = 1.0;
        jac[2] = -self.omega0 * self.omega0;
        jac[3] = -2.0 * self.zeta * self.omega0;
        true
    }
    fn forcing_period(&self) -> Option<f64> {
        (self.force != 0.0 && self.omega != 0.0).then(|| std::f64::consts::TAU / self.omega.abs())
    }
}

/// Damped rotation `y' = A y`, `A = [[−a, w], [−w, −a]]`, in `copies` independent copies (state
/// `2·copies`: e.g. a state and its tangent vectors, which obey the same linear law). Exact
/// flow: `e^{At} = e^{−at} R(−wt)` on each pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampedRotation {
    pub a: f64,
    pub w: f64,
    pub copies: usize,
}

impl DampedRotation {
    /// One copy (dimension 2).
    pub fn new(a: f64, w: f64) -> Self {
        DampedRotation { a, w, copies: 1 }
    }

    /// The exact solution at `t` of one pair started at `y0`.
    pub fn exact(&self, t: f64, y0: [f64; 2]) -> [f64; 2] {
        let (s, c) = (self.w * t).sin_cos();
        let e = (-self.a * t).exp();
        [e * (c * y0[0] + s * y0[1]), e * (-s * y0[0] + c * y0[1])]
    }
}

impl Model for DampedRotation {
    fn dim(&self) -> usize {
        2 * self.copies
    }
    fn rhs(&self, _t: f64, y: &[f64], dydt: &mut [f64]) {
        for (p, d) in y.chunks_exact(2).zip(dydt.chunks_exact_mut(2)) {
            d[0] = -self.a * p[0] + self.w * p[1];
            d[1] = -self.w * p[0] - self.a * p[1];
        }
    }
    fn jacobian(&self, _t: f64, _y: &[f64], jac: &mut [f64]) -> bool {
        let n = self.dim();
        jac.fill(0.0);
        for b in 0..self.copies {
            let (i, j) = (2 * b, 2 * b + 1);
            jac[i * n + i] = -self.a;
            jac[i * n + j] = self.w;
            jac[j * n + i] = -self.w;
            jac[j * n + j] = -self.a;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of `rhs` against the analytic Jacobian.
    fn check_jacobian<M: Model>(m: &M, t: f64, y: &[f64]) {
        let n = m.dim();
        let mut jac = vec![0.0; n * n];
        assert!(m.jacobian(t, y, &mut jac));
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        for j in 0..n {
            let h = 1e-6 * (1.0 + y[j].abs());
            let mut yp = y.to_vec();
            let mut ym = y.to_vec();
            yp[j] += h;
            ym[j] -= h;
            m.rhs(t, &yp, &mut fp);
            m.rhs(t, &ym, &mut fm);
            for i in 0..n {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!(
                    (fd - jac[i * n + j]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "J[{i}][{j}] = {} vs {fd}",
                    jac[i * n + j]
                );
            }
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        check_jacobian(&Lorenz::classic(), 0.0, &[1.3, -2.1, 20.5]);
        check_jacobian(&Duffing::jordan_smith(0.3), 0.7, &[1.1, -0.4]);
        let lo = LinearOscillator {
            zeta: 0.1,
            omega0: 2.0,
            force: 0.5,
            omega: 1.3,
        };
        check_jacobian(&lo, 0.2, &[0.3, 0.9]);
        let rot = DampedRotation {
            a: 0.2,
            w: 1.5,
            copies: 3,
        };
        check_jacobian(&rot, 0.0, &[0.3, -0.9, 1.1, 0.2, -0.5, 0.7]);
    }

    /// The closed form of `DampedRotation` solves its equation: `d/dt exact = A · exact`,
    /// by central differences.
    #[test]
    fn damped_rotation_closed_form() {
        let m = DampedRotation::new(0.3, 2.0);
        let (t, h, y0) = (1.7, 1e-5, [0.4, -1.2]);
        let (p, q) = (m.exact(t + h, y0), m.exact(t - h, y0));
        let y = m.exact(t, y0);
        let mut f = [0.0; 2];
        m.rhs(t, &y, &mut f);
        for i in 0..2 {
            let d = (p[i] - q[i]) / (2.0 * h);
            assert!((d - f[i]).abs() < 1e-9, "component {i}: {d} vs {}", f[i]);
        }
        assert_eq!(m.exact(0.0, y0), y0);
    }

    #[test]
    fn closed_forms() {
        let lo = LinearOscillator::free(2.0, 3.0);
        let [a, b] = lo.exponents();
        // Eigenvalues of x'' + 12x' + 9x: −6 ± √27.
        assert!((a - (-6.0 + 27f64.sqrt())).abs() < 1e-12);
        assert!((b - (-6.0 - 27f64.sqrt())).abs() < 1e-12);
        assert_eq!(LinearOscillator::free(0.1, 2.0).exponents(), [-0.2, -0.2]);
        assert_eq!(LinearOscillator::free(0.1, 2.0).forcing_period(), None);
        let f = LinearOscillator {
            zeta: 0.0,
            omega0: 1.0,
            force: 3.0,
            omega: 2.0,
        };
        assert!((f.steady_amplitude() - 1.0).abs() < 1e-15);
        let period = Duffing::jordan_smith(0.3).forcing_period().unwrap();
        assert!((period - std::f64::consts::TAU / 1.2).abs() < 1e-15);
    }
}
