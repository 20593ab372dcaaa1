//! The free-response test's table motion (Section 3.2; docs/model.md): at t = 0.1 s a 20 ms
//! half-sine acceleration pulse brings the table to 0.75 m/s; it coasts 0.18 s; a 20 ms
//! half-sine pulse stops it. Each pulse covers V·τ/2, so the table moves 0.15 m in all.
//! The pulse acts along X; [`super::Excitation`]'s angle points it (90° = Y).

use super::Signal;

/// A half-sine accelerate / coast / half-sine decelerate table motion.
#[derive(Clone, Debug, PartialEq)]
pub struct TablePulse {
    /// Start of the first pulse (s).
    pub start: f64,
    /// Coasting velocity V (m/s).
    pub velocity: f64,
    /// Length τ of each half-sine pulse (s).
    pub pulse: f64,
    /// Coasting time between the pulses (s).
    pub coast: f64,
    breakpoints: [f64; 4],
}

impl Default for TablePulse {
    /// The free-response test's pulse: start 0.1 s, V = 0.75 m/s, τ = 20 ms, coast 0.18 s.
    fn default() -> Self {
        Self::new(0.1, 0.75, 0.02, 0.18)
    }
}

impl TablePulse {
    /// A pulse with these parameters.
    pub fn new(start: f64, velocity: f64, pulse: f64, coast: f64) -> Self {
        let b = [
            start,
            start + pulse,
            start + pulse + coast,
            start + 2.0 * pulse + coast,
        ];
        Self {
            start,
            velocity,
            pulse,
            coast,
            breakpoints: b,
        }
    }

    /// Peak acceleration A = πV/(2τ) (m/s²).
    pub fn peak_accel(&self) -> f64 {
        std::f64::consts::PI * self.velocity / (2.0 * self.pulse)
    }

    /// Total table displacement V(τ + coast) (m).
    pub fn displacement(&self) -> f64 {
        self.velocity * (self.pulse + self.coast)
    }

    /// Table velocity and displacement at t, along the pulse direction (closed form).
    pub fn motion(&self, t: f64) -> (f64, f64) {
        let [b0, b1, b2, b3] = self.breakpoints;
        let (v, tau) = (self.velocity, self.pulse);
        let w = std::f64::consts::PI / tau;
        let half = |s: f64| {
            (
                0.5 * v * (1.0 - (w * s).cos()),
                0.5 * v * (s - (w * s).sin() / w),
            )
        };
        if t <= b0 {
            (0.0, 0.0)
        } else if t <= b1 {
            half(t - b0)
        } else if t <= b2 {
            (v, 0.5 * v * tau + v * (t - b1))
        } else if t <= b3 {
            let (dv, dd) = half(t - b2);
            (v - dv, 0.5 * v * tau + v * self.coast + v * (t - b2) - dd)
        } else {
            (0.0, self.displacement())
        }
    }
}

impl Signal for TablePulse {
    fn sample(&self, t: f64) -> [f64; 2] {
        let [b0, b1, b2, b3] = self.breakpoints;
        let a = self.peak_accel();
        let w = std::f64::consts::PI / self.pulse;
        let x = if t > b0 && t < b1 {
            a * (w * (t - b0)).sin()
        } else if t > b2 && t < b3 {
            -a * (w * (t - b2)).sin()
        } else {
            0.0
        };
        [x, 0.0]
    }
    fn breakpoints(&self) -> &[f64] {
        &self.breakpoints
    }
    fn duration(&self) -> f64 {
        self.breakpoints[3]
    }
    fn name(&self) -> &str {
        "free-response table pulse (Section 3.2: 0.75 m/s, 2 x 20 ms half-sines, 0.15 m)"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pulse_reaches_velocity_and_displacement() {
        let p = TablePulse::default();
        // integrate the acceleration numerically (midpoint, fine grid)
        let (mut v, mut d) = (0.0, 0.0);
        let dt = 1e-6;
        let mut vmax: f64 = 0.0;
        for k in 0..400_000 {
            let t = (k as f64 + 0.5) * dt;
            let a = p.sample(t)[0];
            d += v * dt + 0.5 * a * dt * dt;
            v += a * dt;
            vmax = vmax.max(v);
        }
        assert!((vmax - 0.75).abs() < 1e-6, "{vmax}");
        assert!(v.abs() < 1e-6, "{v}");
        assert!((d - 0.15).abs() < 1e-6, "{d}");
        assert!((p.displacement() - 0.15).abs() < 1e-15);
        let (v1, d1) = p.motion(0.2);
        assert!((v1 - 0.75).abs() < 1e-15 && (d1 - (0.0075 + 0.75 * 0.08)).abs() < 1e-12);
        assert!((p.motion(1.0).1 - 0.15).abs() < 1e-15);
        // continuity of the closed form at the breakpoints
        for b in p.breakpoints() {
            let (va, da) = p.motion(b - 1e-12);
            let (vb, db) = p.motion(b + 1e-12);
            assert!((va - vb).abs() < 1e-9 && (da - db).abs() < 1e-9);
        }
    }
}
