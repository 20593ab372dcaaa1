//! Automatic method choice, in the manner of LSODA: integrate explicitly (Dormand–Prince)
//! while the problem is not stiff, switch to the implicit method when it is, and back.
//!
//! Explicit → implicit: Hairer's stiffness test in Dormand–Prince (h|λ| ≥ 3.25, the edge of
//! its stability region, on 15 accepted steps without 6 non-stiff ones in between: the step
//! size is limited by stability rather than accuracy). Implicit → explicit: the implicit
//! method's h·ρ(J) (power iteration on its Jacobian) stays below 2 for 10 steps in a row,
//! so Dormand–Prince could take the same steps without going unstable, and more cheaply.

use super::driver::{Attempt, Stepper, drive};
use super::{
    DenseOutput, Dopri5, Dopri5Settings, ImplicitSettings, Integrator, Observer, OdeProblem,
    Outcome, Rodas4, Stats,
};
use crate::error::Result;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Explicit,
    Implicit,
}

/// Dormand–Prince and Rodas4, switched by stiffness.
pub struct Auto {
    explicit: Dopri5,
    implicit: Rodas4,
    mode: Mode,
    dense_from: Mode,
    stiff_count: usize,
    nonstiff_count: usize,
    easy_count: usize,
    h_last: f64,
    settings: ImplicitSettings,
}

impl Auto {
    /// An automatic integrator with these settings: both methods take their common
    /// [`ImplicitSettings::step`], Dormand–Prince its default controller.
    pub fn new(settings: ImplicitSettings) -> Self {
        let explicit =
            Dopri5::new(Dopri5Settings::new(settings.step.clone()).with_stiffness_detection(true));
        Self {
            explicit,
            implicit: Rodas4::new(settings.clone()),
            mode: Mode::Explicit,
            dense_from: Mode::Explicit,
            stiff_count: 0,
            nonstiff_count: 0,
            easy_count: 0,
            h_last: 0.0,
            settings,
        }
    }

    fn switch<P: OdeProblem + ?Sized>(&mut self, p: &P, to: Mode, h: f64, stats: &mut Stats) {
        let (t, y) = match self.mode {
            Mode::Explicit => (self.explicit.t(), self.explicit.y().to_vec()),
            Mode::Implicit => (self.implicit.t(), self.implicit.y().to_vec()),
        };
        match to {
            Mode::Explicit => {
                self.explicit.settings.step.h_init = Some(h);
                self.explicit.begin(p, t, &y, stats);
            }
            Mode::Implicit => {
                self.implicit.settings.step.h_init = Some(h);
                self.implicit.begin(p, t, &y, stats);
            }
        }
        self.mode = to;
        self.stiff_count = 0;
        self.nonstiff_count = 0;
        self.easy_count = 0;
        stats.method_switches += 1;
    }
}

impl Stepper for Auto {
    fn method_name(&self) -> &'static str {
        "auto(dopri5+rodas4)"
    }

    fn prepare<P: OdeProblem + ?Sized>(&mut self, p: &P) -> Result<()> {
        self.explicit.prepare(p)?;
        self.implicit.prepare(p)
    }

    fn begin<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        t0: f64,
        y0: &[f64],
        stats: &mut Stats,
    ) -> f64 {
        self.mode = Mode::Explicit;
        self.dense_from = Mode::Explicit;
        self.stiff_count = 0;
        self.nonstiff_count = 0;
        self.explicit.settings.step.h_init = self.settings.step.h_init;
        self.explicit.begin(p, t0, y0, stats)
    }

    fn attempt<P: OdeProblem + ?Sized>(
        &mut self,
        p: &P,
        h: f64,
        t_new: f64,
        stats: &mut Stats,
    ) -> Attempt {
        let a = match self.mode {
            Mode::Explicit => self.explicit.attempt(p, h, t_new, stats),
            Mode::Implicit => self.implicit.attempt(p, h, t_new, stats),
        };
        if let Attempt::Accepted { h_next } = a {
            self.dense_from = self.mode;
            self.h_last = h;
            match self.mode {
                Mode::Explicit => {
                    if self.explicit.stiffness() > 3.25 {
                        self.nonstiff_count = 0;
                        self.stiff_count += 1;
                        if self.stiff_count >= 15 {
                            self.switch(p, Mode::Implicit, h_next, stats);
                        }
                    } else {
                        self.nonstiff_count += 1;
                        if self.nonstiff_count >= 6 {
                            self.stiff_count = 0;
                        }
                    }
                }
                Mode::Implicit => {
                    let h_rho = h * self.implicit.spectral_radius();
                    if h_rho < 2.0 {
                        self.easy_count += 1;
                        if self.easy_count >= 10 {
                            self.switch(p, Mode::Explicit, h_next, stats);
                        }
                    } else {
                        self.easy_count = 0;
                    }
                }
            }
        }
        a
    }

    fn dense(&self) -> &dyn DenseOutput {
        match self.dense_from {
            Mode::Explicit => self.explicit.dense(),
            Mode::Implicit => self.implicit.dense(),
        }
    }

    fn limit_dense(&mut self, m: usize) {
        self.explicit.limit_dense(m);
        self.implicit.limit_dense(m);
    }

    fn complete_dense(&mut self) {
        match self.dense_from {
            Mode::Explicit => self.explicit.complete_dense(),
            Mode::Implicit => self.implicit.complete_dense(),
        }
    }

    fn restart_at<P: OdeProblem + ?Sized>(&mut self, p: &P, t: f64, y: &[f64], stats: &mut Stats) {
        match self.mode {
            Mode::Explicit => self.explicit.restart_at(p, t, y, stats),
            Mode::Implicit => self.implicit.restart_at(p, t, y, stats),
        }
    }

    fn redo_at_kinks(&self) -> bool {
        // as the method that took the step, unless it just handed over
        self.mode == Mode::Explicit && self.dense_from == Mode::Explicit
    }

    fn kink_weights(&self, frac: f64) -> [f64; 2] {
        // asked only while redo_at_kinks holds: the explicit method's steps
        self.explicit.kink_weights(frac)
    }

    fn kink_crossed(&mut self) {
        match self.mode {
            Mode::Explicit => self.explicit.kink_crossed(),
            Mode::Implicit => self.implicit.kink_crossed(),
        }
    }

    fn trial_state(&self) -> &[f64] {
        match self.mode {
            Mode::Explicit => self.explicit.trial_state(),
            Mode::Implicit => self.implicit.trial_state(),
        }
    }

    fn t(&self) -> f64 {
        match self.mode {
            Mode::Explicit => self.explicit.t(),
            Mode::Implicit => self.implicit.t(),
        }
    }

    fn y(&self) -> &[f64] {
        match self.mode {
            Mode::Explicit => self.explicit.y(),
            Mode::Implicit => self.implicit.y(),
        }
    }
}

impl Integrator for Auto {
    fn name(&self) -> &'static str {
        "auto(dopri5+rodas4)"
    }

    fn integrate<P: OdeProblem + ?Sized, O: Observer + ?Sized>(
        &mut self,
        p: &P,
        t0: f64,
        y0: &[f64],
        t_end: f64,
        observer: &mut O,
    ) -> Result<Outcome> {
        let params = self.settings.step.clone();
        drive(self, p, t0, y0, t_end, &params, observer)
    }
}
