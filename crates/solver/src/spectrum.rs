//! Amplitude spectrum of a uniformly sampled series, and its dominant lines.
//!
//! [`Spectrum`] holds an FFT plan (rustfft) and all buffers for one series length, so that a worker
//! analysing many operating points plans once. The series is demeaned (the DC line is of no
//! interest and would leak into the lowest bins), multiplied by a periodic Hann window
//! `w_j = ½(1 − cos 2πj/N)`, transformed, and scaled so that a sine of amplitude `A` centred on a
//! bin reads `A` (single-sided: `2|X_k| / Σw`).
//!
//! Peaks are local maxima of the amplitude spectrum (DC excluded). Their position is refined by a
//! parabola through the logarithms of the three bins around the maximum (for the Hann window's
//! near-Gaussian main lobe this is far less biased than a parabola on the magnitudes), and the
//! amplitude is corrected by the Hann kernel at that offset, `W(δ) = sinc(δ) / (1 − δ²)`, which
//! removes the scalloping loss of a line between two bins.
//!
//! Frequencies are returned in units of a reference frequency given as the number of samples per
//! reference period: bin `k` of an `N`-point series sampled `s` times per period lies at `k s / N`.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::report::SpectralPeak;

/// Errors of the spectrum analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SpectrumError {
    #[error("spectrum length {0} is too short (need at least 8 samples)")]
    TooShort(usize),
    #[error("series has {got} samples, the spectrum was planned for {expected}")]
    LengthMismatch { expected: usize, got: usize },
    #[error("series contains non-finite values")]
    NonFinite,
}

/// An FFT plan with its buffers, for series of one length.
pub struct Spectrum {
    len: usize,
    fft: Arc<dyn Fft<f64>>,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    window: Vec<f64>,
    window_sum: f64,
    amplitude: Vec<f64>,
}

impl std::fmt::Debug for Spectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spectrum").field("len", &self.len).finish()
    }
}

/// The Hann kernel's magnitude at an offset `delta` (in bins) from a line, normalised to 1 at 0.
fn hann_kernel(delta: f64) -> f64 {
    let d = delta.abs();
    if d < 1e-9 {
        return 1.0;
    }
    if (d - 1.0).abs() < 1e-9 {
        // Limit of sinc(δ)/(1 − δ²) at δ → 1.
        return 0.5;
    }
    let x = std::f64::consts::PI * d;
    (x.sin() / x) / (1.0 - d * d)
}

impl Spectrum {
    /// Plan for series of `len` samples.
    pub fn new(len: usize) -> Result<Self, SpectrumError> {
        if len < 8 {
            return Err(SpectrumError::TooShort(len));
        }
        let fft = FftPlanner::<f64>::new().plan_fft_forward(len);
        let scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        let window: Vec<f64> = (0..len)
            .map(|j| 0.5 * (1.0 - (std::f64::consts::TAU * j as f64 / len as f64).cos()))
            .collect();
        let window_sum = window.iter().sum();
        Ok(Spectrum {
            len,
            fft,
            buffer: vec![Complex::new(0.0, 0.0); len],
            scratch,
            window,
            window_sum,
            amplitude: vec![0.0; len / 2 + 1],
        })
    }

    /// Series length this plan is for.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false (a plan has at least 8 samples); for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Single-sided, window-corrected amplitude of bins `0..=N/2` of the demeaned series.
    pub fn amplitudes(&mut self, x: &[f64]) -> Result<&[f64], SpectrumError> {
        if x.len() != self.len {
            return Err(SpectrumError::LengthMismatch {
                expected: self.len,
                got: x.len(),
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(SpectrumError::NonFinite);
        }
        let mean = x.iter().sum::<f64>() / self.len as f64;
        for ((b, &v), &w) in self.buffer.iter_mut().zip(x).zip(&self.window) {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        self.fft
            .process_with_scratch(&mut self.buffer, &mut self.scratch);
        let half = self.len / 2;
        for (k, a) in self.amplitude.iter_mut().enumerate() {
            // DC and (even N) Nyquist have no mirror image, all other bins are doubled.
            let single_sided = if k == 0 || (self.len.is_multiple_of(2) && k == half) {
                1.0
            } else {
                2.0
            };
            *a = single_sided * self.buffer[k].norm() / self.window_sum;
        }
        Ok(&self.amplitude)
    }

    /// The `max_peaks` strongest lines (strongest first) with amplitude above `floor` times the
    /// strongest, into `out` (cleared first). `samples_per_period` is the number of samples per
    /// period of the reference frequency in which `frequency` is expressed.
    pub fn peaks(
        &mut self,
        x: &[f64],
        samples_per_period: f64,
        max_peaks: usize,
        floor: f64,
        out: &mut Vec<SpectralPeak>,
    ) -> Result<(), SpectrumError> {
        out.clear();
        self.amplitudes(x)?;
        let a = &self.amplitude;
        let half = a.len() - 1;
        let bin_to_freq = samples_per_period / self.len as f64;
        for k in 1..half {
            if !(a[k] > a[k - 1] && a[k] >= a[k + 1]) {
                continue;
            }
            let (l, c, r) = (a[k - 1], a[k], a[k + 1]);
            let delta = if l > 0.0 && r > 0.0 {
                let (ll, lc, lr) = (l.ln(), c.ln(), r.ln());
                let den = ll - 2.0 * lc + lr;
                if den < 0.0 {
                    (0.5 * (ll - lr) / den).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            } else {
                0.0
            };
            out.push(SpectralPeak {
                frequency: (k as f64 + delta) * bin_to_freq,
                amplitude: c / hann_kernel(delta),
            });
        }
        out.sort_by(|p, q| q.amplitude.total_cmp(&p.amplitude));
        if let Some(strongest) = out.first().map(|p| p.amplitude) {
            out.retain(|p| p.amplitude >= floor * strongest && p.amplitude > 0.0);
        }
        out.truncate(max_peaks);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;
    use std::f64::consts::TAU;

    /// Direct O(N²) DFT of the demeaned, Hann-windowed series, scaled like `amplitudes`.
    fn naive_amplitudes(x: &[f64]) -> Vec<f64> {
        let n = x.len();
        let mean = x.iter().sum::<f64>() / n as f64;
        let w: Vec<f64> = (0..n)
            .map(|j| 0.5 * (1.0 - (TAU * j as f64 / n as f64).cos()))
            .collect();
        let wsum: f64 = w.iter().sum();
        (0..=n / 2)
            .map(|k| {
                let (mut re, mut im) = (0.0, 0.0);
                for j in 0..n {
                    let ang = -TAU * (k * j % n) as f64 / n as f64;
                    re += (x[j] - mean) * w[j] * ang.cos();
                    im += (x[j] - mean) * w[j] * ang.sin();
                }
                let s = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                    1.0
                } else {
                    2.0
                };
                s * (re * re + im * im).sqrt() / wsum
            })
            .collect()
    }

    #[test]
    fn matches_naive_dft_on_random_input() {
        for &n in &[64usize, 100, 243, 512] {
            let mut rng = SplitMix64::new(n as u64);
            let x: Vec<f64> = (0..n).map(|_| rng.next_f64() * 2.0 - 1.0 + 0.3).collect();
            let mut s = Spectrum::new(n).unwrap();
            let fast = s.amplitudes(&x).unwrap().to_vec();
            let slow = naive_amplitudes(&x);
            for (k, (a, b)) in fast.iter().zip(&slow).enumerate() {
                assert!((a - b).abs() < 1e-12, "n {n} bin {k}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn recovers_lines_of_a_sum_of_sines() {
        // 64 reference periods, 32 samples each; lines at 1, 0.5 (period 2) and an off-bin
        // 2.3171, amplitudes 1, 0.3, 0.05.
        let periods = 64;
        let per = 32;
        let n = periods * per;
        let lines = [(1.0, 1.0, 0.3), (0.5, 0.3, 1.1), (2.3171, 0.05, -0.4)];
        let x: Vec<f64> = (0..n)
            .map(|j| {
                let t = j as f64 / per as f64; // in reference periods
                2.0 + lines
                    .iter()
                    .map(|&(f, a, ph)| a * (TAU * f * t + ph).cos())
                    .sum::<f64>()
            })
            .collect();
        let mut s = Spectrum::new(n).unwrap();
        let mut peaks = Vec::new();
        s.peaks(&x, per as f64, 8, 1e-3, &mut peaks).unwrap();
        assert_eq!(peaks.len(), 3, "{peaks:?}");
        let bin = 1.0 / periods as f64;
        for (p, &(f, a, _)) in peaks.iter().zip(&lines) {
            assert!((p.frequency - f).abs() < 0.02 * bin, "{p:?} vs {f}");
            assert!((p.amplitude - a).abs() < 0.01 * a, "{p:?} vs {a}");
        }
        // Re-use of the plan on another series gives that series' answer.
        let y: Vec<f64> = (0..n)
            .map(|j| 0.7 * (TAU * 3.0 * j as f64 / per as f64).sin())
            .collect();
        s.peaks(&y, per as f64, 8, 1e-3, &mut peaks).unwrap();
        assert_eq!(peaks.len(), 1);
        assert!((peaks[0].frequency - 3.0).abs() < 1e-9);
        assert!((peaks[0].amplitude - 0.7).abs() < 1e-9);
    }

    #[test]
    fn off_bin_lines_are_corrected_for_scalloping() {
        let n = 1024;
        let mut s = Spectrum::new(n).unwrap();
        let mut peaks = Vec::new();
        for i in 0..=10 {
            let f = 100.0 + i as f64 / 10.0; // in bins (samples_per_period = n)
            let x: Vec<f64> = (0..n)
                .map(|j| (TAU * f * j as f64 / n as f64).cos())
                .collect();
            s.peaks(&x, n as f64, 1, 1e-3, &mut peaks).unwrap();
            assert!((peaks[0].frequency - f).abs() < 0.02, "{f}: {peaks:?}");
            assert!((peaks[0].amplitude - 1.0).abs() < 0.01, "{f}: {peaks:?}");
        }
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(Spectrum::new(4), Err(SpectrumError::TooShort(4))));
        let mut s = Spectrum::new(16).unwrap();
        assert!(s.amplitudes(&[0.0; 15]).is_err());
        let mut x = [0.0; 16];
        x[3] = f64::NAN;
        assert_eq!(s.amplitudes(&x).unwrap_err(), SpectrumError::NonFinite);
        // A constant series has no lines.
        let mut peaks = Vec::new();
        s.peaks(&[1.0; 16], 4.0, 4, 1e-3, &mut peaks).unwrap();
        assert!(peaks.is_empty(), "{peaks:?}");
    }
}
