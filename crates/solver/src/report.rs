//! What the analysis of one operating point produces: plain data, shared by the point command
//! and the sweep engine.

use crate::integrate::Stats;

/// The regime label of one operating point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Regime {
    /// The stroboscopic sequence repeats after `period` samples.
    Periodic,
    /// No period up to `p_max`, largest exponent zero within its error band.
    QuasiPeriodic,
    /// Largest exponent above zero beyond its error band.
    Chaotic,
    /// The response grew past the bound or became non-finite.
    Unbounded,
    /// The transient budget ran out before the motion settled, or the evidence disagrees.
    Unconverged,
}

impl Regime {
    /// The label as written in outputs: `periodic`, `quasi-periodic`, `chaotic`, `unbounded`,
    /// `unconverged`.
    pub fn as_str(self) -> &'static str {
        match self {
            Regime::Periodic => "periodic",
            Regime::QuasiPeriodic => "quasi-periodic",
            Regime::Chaotic => "chaotic",
            Regime::Unbounded => "unbounded",
            Regime::Unconverged => "unconverged",
        }
    }

    /// Parse the written form back.
    pub fn parse(s: &str) -> Option<Regime> {
        Some(match s {
            "periodic" => Regime::Periodic,
            "quasi-periodic" => Regime::QuasiPeriodic,
            "chaotic" => Regime::Chaotic,
            "unbounded" => Regime::Unbounded,
            "unconverged" => Regime::Unconverged,
            _ => return None,
        })
    }
}

/// The contact label used in gear dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ContactLabel {
    /// Teeth stay in drive-side contact.
    NoImpact,
    /// Teeth separate but never touch the back side.
    SingleSided,
    /// Teeth hit the back side too.
    DoubleSided,
}

impl ContactLabel {
    pub fn as_str(self) -> &'static str {
        match self {
            ContactLabel::NoImpact => "no-impact",
            ContactLabel::SingleSided => "single-sided-impact",
            ContactLabel::DoubleSided => "double-sided-impact",
        }
    }
}

/// Shares of recorded time in each contact state, and the label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Share of time with `x_n > b`.
    pub drive: f64,
    /// Share of time with `|x_n| ≤ b`.
    pub separation: f64,
    /// Share of time with `x_n < −b`.
    pub back: f64,
    pub label: ContactLabel,
}

/// One dominant line of the `x_n` spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectralPeak {
    /// Frequency in units of the meshing frequency ω_h.
    pub frequency: f64,
    /// Amplitude (single-sided, window-corrected).
    pub amplitude: f64,
}

/// Everything known about one simulated operating point.
#[derive(Debug, Clone, PartialEq)]
pub struct PointReport {
    pub regime: Regime,
    /// Period in forcing periods when `regime` is periodic.
    pub period: Option<u32>,
    /// Largest Lyapunov exponent per unit τ (NaN when not computed).
    pub lyapunov_max: f64,
    /// Its error estimate from block averages (NaN when not computed).
    pub lyapunov_error: f64,
    /// Half-width of the zero band that decided the label, per unit τ like `lyapunov_max`:
    /// `max(lyapunov_band · error, lyapunov_floor / T)` (NaN when λ was not computed).
    pub lyapunov_band: f64,
    /// The section period `T` in τ: the forcing period, or `unforced_interval` for an
    /// unforced model. `lyapunov_max · T` is the exponent per period, free of the time unit.
    pub section_period: f64,
    /// The full spectrum per unit τ, when asked for.
    pub lyapunov_spectrum: Option<Vec<f64>>,
    /// Forcing periods integrated before recording.
    pub transient_periods: u32,
    /// Whether the stroboscopic sequence settled within the transient budget.
    pub settled: bool,
    /// Contact shares over the recorded window (None for models without a mesh).
    pub contact: Option<Contact>,
    /// Dominant spectral lines of the mesh displacement (or of component 0), strongest first.
    pub spectral_peaks: Vec<SpectralPeak>,
    /// Range and RMS of the mesh displacement over the recorded window.
    pub xn_min: f64,
    pub xn_max: f64,
    pub xn_rms: f64,
    /// Recorded Poincaré points, `dim` components each, row after row.
    pub poincare: Vec<f64>,
    /// State dimension (row length of `poincare`).
    pub dim: usize,
    /// State at the end of the recording (of the last one, when the transient was retried).
    pub final_state: Vec<f64>,
    /// The state the next point of a continuation starts from, by
    /// `AnalysisSettings::handover`: the final state (the end of the last record, the
    /// default) or the end of the last transient, where that record begins. Known as soon as
    /// the record is judged (so the next point can start while this one's Lyapunov run, label
    /// and orbit check go on), or where the transient may be retried once λ has decided; after
    /// a failure in the transient or the record, the state there unless the response blew up.
    /// `None`: no usable state.
    pub handover: Option<Vec<f64>>,
    /// Integrator counters over the whole point.
    pub stats: Stats,
    /// A human-readable reason when the regime is `unbounded` or `unconverged`.
    pub note: Option<String>,
    /// For a periodic point whose orbit was refined by shooting
    /// ([`crate::orbit::verify_periodic_bevel`]): the largest Floquet multiplier modulus, and
    /// the relative residual of the refined orbit. `None` when not refined.
    pub floquet_max: Option<f64>,
    pub orbit_residual: Option<f64>,
    /// Whether the orbit check ran on this report already (in the analysis, see
    /// [`crate::classify::OrbitCheck`]), so [`crate::orbit::verify_periodic`] leaves it alone.
    pub orbit_checked: bool,
}

impl PointReport {
    /// [`PointReport::final_state`] when a continuation can start from it: finite, of the
    /// report's dimension, and not from a response that blew up.
    pub fn usable_final_state(&self) -> Option<Vec<f64>> {
        (self.regime != Regime::Unbounded
            && self.final_state.len() == self.dim
            && self.final_state.iter().all(|x| x.is_finite()))
        .then(|| self.final_state.clone())
    }

    /// The report an analysis starts from: nothing known yet (`unconverged`, no period, NaN
    /// measures), the final state the initial one.
    pub fn starting(dim: usize, y0: &[f64]) -> Self {
        PointReport {
            regime: Regime::Unconverged,
            period: None,
            lyapunov_max: f64::NAN,
            lyapunov_error: f64::NAN,
            lyapunov_band: f64::NAN,
            section_period: f64::NAN,
            lyapunov_spectrum: None,
            transient_periods: 0,
            settled: false,
            contact: None,
            spectral_peaks: Vec::new(),
            xn_min: f64::NAN,
            xn_max: f64::NAN,
            xn_rms: f64::NAN,
            poincare: Vec::new(),
            dim,
            final_state: y0.to_vec(),
            handover: None,
            stats: Stats::default(),
            note: None,
            floquet_max: None,
            orbit_residual: None,
            orbit_checked: false,
        }
    }
}
