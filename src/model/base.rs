//! The rigid base chain (MODEL §1, §6): sphere j at (j + δx_j, Z(j)) in units
//! of l0, with seeded jitter δx_j and heights from the topography. The same
//! seed gives the same base bit for bit.

use crate::config::{BaseParams, Distribution, TopographyParams};
use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::{num_complex::Complex, FftPlanner};

/// The base: `dx[b]` and `z[b]` for sphere j = j_min + b.
#[derive(Debug, Clone, PartialEq)]
pub struct Base {
    pub j_min: i64,
    /// Horizontal jitter δx_j [l0].
    pub dx: Vec<f64>,
    /// Height Z(j) [l0].
    pub z: Vec<f64>,
}

/// Stream numbers of the base's ChaCha generator: one for the jitter, one
/// for the heights, so changing the topography leaves the jitter alone.
const STREAM_JITTER: u64 = 1;
const STREAM_HEIGHTS: u64 = 2;

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// A standard normal deviate by Box–Muller, written out so the sequence does
/// not depend on a distribution crate's algorithm.
fn gaussian(r: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - r.random::<f64>();
    let u2: f64 = r.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn rescale_rms(z: &mut [f64], rms: f64) {
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    z.iter_mut().for_each(|h| *h -= mean);
    let cur = (z.iter().map(|h| h * h).sum::<f64>() / n).sqrt();
    if cur > 0.0 {
        z.iter_mut().for_each(|h| *h *= rms / cur);
    }
}

/// Self-affine heights by spectral synthesis: random phases, amplitude
/// ∝ q^−(1+2H)/2 so the power spectrum goes as q^−(1+2H), wavelengths from
/// the whole base down to `min_wavelength`, then scaled to the rms.
fn self_affine(
    n: usize,
    hurst: f64,
    min_wavelength: f64,
    rms: f64,
    r: &mut ChaCha8Rng,
) -> Vec<f64> {
    let m = n.next_power_of_two().max(2);
    let mut spec = vec![Complex::new(0.0, 0.0); m];
    let k_max = ((m as f64 / min_wavelength).floor() as usize).min(m / 2);
    for k in 1..=k_max {
        let amp = (k as f64).powf(-(1.0 + 2.0 * hurst) / 2.0);
        let phase = 2.0 * std::f64::consts::PI * r.random::<f64>();
        let c = Complex::from_polar(amp, phase);
        spec[k] = c;
        if k != m - k {
            spec[m - k] = c.conj();
        }
    }
    FftPlanner::new().plan_fft_inverse(m).process(&mut spec);
    let mut z: Vec<f64> = spec[..n].iter().map(|c| c.re).collect();
    rescale_rms(&mut z, rms);
    z
}

impl Base {
    /// The base as the steppers hold it, `[δx_j, Z(j)]` per sphere from
    /// j_min, each number converted by `f` (to the stepper's precision).
    pub fn table<T>(&self, f: impl Fn(f64) -> T) -> Vec<[T; 2]> {
        self.dx
            .iter()
            .zip(&self.z)
            .map(|(&dx, &z)| [f(dx), f(z)])
            .collect()
    }

    /// Builds the base for a resolved parameter set.
    pub fn build(p: &BaseParams) -> Result<Self> {
        let n = p.length as usize;
        let mut rj = rng(p.seed, STREAM_JITTER);
        let dx: Vec<f64> = (0..n)
            .map(|_| p.jitter * (2.0 * rj.random::<f64>() - 1.0))
            .collect();
        let mut rh = rng(p.seed, STREAM_HEIGHTS);
        let z = match &p.topography {
            TopographyParams::Flat => vec![0.0; n],
            TopographyParams::Sine {
                amplitude,
                wavelength,
            } => (0..n)
                .map(|b| {
                    let j = (p.j_min + b as i64) as f64;
                    amplitude * (2.0 * std::f64::consts::PI * j / wavelength).sin()
                })
                .collect(),
            TopographyParams::Random { rms, distribution } => {
                let mut z: Vec<f64> = match distribution {
                    Distribution::Uniform => (0..n)
                        .map(|_| 3f64.sqrt() * rms * (2.0 * rh.random::<f64>() - 1.0))
                        .collect(),
                    Distribution::Gaussian => (0..n).map(|_| rms * gaussian(&mut rh)).collect(),
                };
                // Independent heights: subtract the sample mean so the base's
                // mean level is 0 like the other topographies.
                let mean = z.iter().sum::<f64>() / n as f64;
                z.iter_mut().for_each(|h| *h -= mean);
                z
            }
            TopographyParams::SelfAffine {
                rms,
                hurst,
                min_wavelength,
            } => self_affine(n, *hurst, *min_wavelength, *rms, &mut rh),
            TopographyParams::File { path, heights, .. } => {
                if heights.len() < n {
                    return Err(Error::config(
                        "base.topography.path",
                        path,
                        format!("≥ {n} heights"),
                        format!("the file has {} heights", heights.len()),
                    ));
                }
                heights[..n].to_vec()
            }
        };
        Ok(Base {
            j_min: p.j_min,
            dx,
            z,
        })
    }

    pub fn len(&self) -> usize {
        self.z.len()
    }

    pub fn is_empty(&self) -> bool {
        self.z.is_empty()
    }

    /// One past the last sphere index j.
    pub fn j_end(&self) -> i64 {
        self.j_min + self.len() as i64
    }

    /// The base spheres (x, z) that can lie within l0 of x: j = ⌊x⌋ − 1 …
    /// ⌊x⌋ + 2, as the steppers' contact search (|δx_j| < 0.5).
    pub fn near(&self, x: f64) -> impl Iterator<Item = (f64, f64)> + '_ {
        let j0 = x.floor() as i64 - 1;
        (j0..j0 + 4)
            .filter(|&j| j >= self.j_min && j < self.j_end())
            .map(|j| {
                let b = (j - self.j_min) as usize;
                (j as f64 + self.dx[b], self.z[b])
            })
    }

    /// Highest base sphere centre.
    pub fn max_height(&self) -> f64 {
        self.z.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }

    /// Root-mean-square height about the mean.
    pub fn rms_height(&self) -> f64 {
        let n = self.z.len() as f64;
        let mean = self.z.iter().sum::<f64>() / n;
        (self.z.iter().map(|h| (h - mean).powi(2)).sum::<f64>() / n).sqrt()
    }
}
