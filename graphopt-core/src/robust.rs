//! Robust kernels: M-estimators that bound the influence of large errors (outliers).
//!
//! As in g2o, a kernel acts on the squared whitened error of an edge, `s = eᵀ Ω e`, and the
//! objective becomes
//!
//! ```text
//! x* = argmin_x  Σ_k ρ_k(e_k(x)ᵀ Ω_k e_k(x))
//! ```
//!
//! A kernel returns `[ρ(s), ρ'(s), ρ''(s)]` ([`RobustKernel::robustify`]). Every kernel here has
//! `ρ(0) = 0` and `ρ'(0) = 1`, so small errors cost what they cost without a kernel.
//!
//! **Iteratively reweighted least squares.** Each linearization replaces the information of
//! an edge by `Ω' = ρ'(s)·Ω` (g2o's `robustInformation`), so it adds `ρ'(s)·JᵀΩJ` to `H` and
//! `ρ'(s)·JᵀΩe` to `b`, and `ρ(s)` to the cost. `b` is then exactly half the gradient of the
//! robust cost, and `H` its first-order (Gauss-Newton) approximation: the `ρ''` term
//! `2ρ''(s)·JᵀΩe eᵀΩJ` is left out, as g2o does by default, because it can make `H` indefinite.
//! The weight `ρ'(s)` must be non-negative.
//!
//! **Width convention.** Every built-in kernel has a width `δ > 0` in units of the *whitened
//! error norm* `√s = ‖e‖_Ω` (a number of standard deviations), not of chi2: the kernel starts to
//! down-weight an edge around `√s ≈ δ`. Where g2o's own parameter is on the chi2 scale
//! (Geman-McClure, DCS) the kernel here uses `δ²` in its place, so that one width means the
//! same thing for every kernel; with g2o's usual width 1 the two agree. The default width of
//! every kernel is g2o's, `δ = 1` ([`DEFAULT_WIDTH`]).
//!
//! | kernel | `ρ(s)` | weight `ρ'(s)` |
//! |---|---|---|
//! | [`Huber`] | `s` if `√s ≤ δ`, else `2δ√s − δ²` | `min(1, δ/√s)` |
//! | [`PseudoHuber`] | `2δ²(√(1 + s/δ²) − 1)` | `1/√(1 + s/δ²)` |
//! | [`Cauchy`] | `δ² ln(1 + s/δ²)` | `1/(1 + s/δ²)` |
//! | [`GemanMcClure`] | `δ² s/(δ² + s)` | `δ⁴/(δ² + s)²` |
//! | [`Welsch`] | `δ²(1 − exp(−s/δ²))` | `exp(−s/δ²)` |
//! | [`Fair`] | `2δ²(√s/δ − ln(1 + √s/δ))` | `1/(1 + √s/δ)` |
//! | [`Tukey`] | `δ²/3·(1 − (1 − s/δ²)³)` if `√s ≤ δ`, else `δ²/3` | `(1 − s/δ²)²`, 0 beyond `δ` |
//! | [`Saturated`] | `min(s, δ²)` | 1 if `√s ≤ δ`, else 0 |
//! | [`Dcs`] | `s` if `s ≤ Φ`, else `Φ(3s − Φ)/(Φ + s)`, `Φ = δ²` | `min(1, 2Φ/(Φ + s))²` |
//!
//! DCS (dynamic covariance scaling, Agarwal et al. 2013) scales the information of an edge by
//! `w² = min(1, 2Φ/(Φ + s))²`. g2o's `RobustKernelDCS` returns `ρ = w²s`, whose derivative is
//! negative for `s > Φ` (a negative weight, an indefinite `H`); here `ρ` is instead the cost
//! whose IRLS weight is exactly the DCS scaling, `ρ' = w²`, which is what DCS does to `H`.

use std::sync::Arc;

/// g2o's default kernel width (`-robustKernelWidth 1`), in units of the whitened error norm.
pub const DEFAULT_WIDTH: f64 = 1.0;

/// A robust kernel `ρ`, applied to the squared whitened error `s = eᵀ Ω e` of an edge.
///
/// Implement it to use your own M-estimator; set it with
/// [`Graph::set_robust_kernel`](crate::Graph::set_robust_kernel) (every edge of a type),
/// [`Graph::set_edge_robust_kernel`](crate::Graph::set_edge_robust_kernel) (one edge) or
/// [`Graph::set_robust_kernel_where`](crate::Graph::set_robust_kernel_where) (edges chosen by
/// their vertices).
///
/// ```
/// use graphopt_core::robust::RobustKernel;
/// /// `ρ(s) = 2(√(1 + s) − 1)`: pseudo-Huber of width 1.
/// struct Smooth;
/// impl RobustKernel for Smooth {
///     fn robustify(&self, s: f64) -> [f64; 3] {
///         let r = (1.0 + s).sqrt();
///         [2.0 * (r - 1.0), 1.0 / r, -0.5 / (r * r * r)]
///     }
/// }
/// assert_eq!(Smooth.robustify(0.0), [0.0, 1.0, -0.5]);
/// ```
pub trait RobustKernel: Send + Sync {
    /// `[ρ(s), ρ'(s), ρ''(s)]` for `s = eᵀ Ω e ≥ 0`. `ρ'(s)` (the IRLS weight) must be finite
    /// and non-negative; `ρ(s)` should be non-decreasing with `ρ(0) = 0`.
    fn robustify(&self, s: f64) -> [f64; 3];

    /// A short name for reports.
    fn name(&self) -> &str {
        "custom"
    }
}

macro_rules! kernel {
    ($(#[$doc:meta])* $name:ident, $label:literal) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name {
            /// Width `δ`, in units of the whitened error norm `√(eᵀΩe)`.
            pub delta: f64,
        }

        impl $name {
            /// A kernel of width `delta` (in units of the whitened error norm `√(eᵀΩe)`).
            pub fn new(delta: f64) -> Self {
                Self { delta }
            }
        }

        impl Default for $name {
            /// The kernel with g2o's default width, [`DEFAULT_WIDTH`].
            fn default() -> Self {
                Self::new(DEFAULT_WIDTH)
            }
        }

        impl RobustKernel for $name {
            fn robustify(&self, s: f64) -> [f64; 3] {
                self.eval(s)
            }
            fn name(&self) -> &str {
                $label
            }
        }
    };
}

kernel!(
    /// Huber: quadratic up to `√s = δ`, linear in `√s` beyond.
    Huber,
    "huber"
);
kernel!(
    /// Pseudo-Huber: a smooth Huber, `2δ²(√(1 + s/δ²) − 1)`.
    PseudoHuber,
    "pseudohuber"
);
kernel!(
    /// Cauchy (Lorentzian): `δ² ln(1 + s/δ²)`; weight ½ at `√s = δ`.
    Cauchy,
    "cauchy"
);
kernel!(
    /// Geman-McClure: `δ² s/(δ² + s)`, bounded by `δ²`; weight ¼ at `√s = δ`. (g2o's parameter
    /// is on the chi2 scale; this one is `δ²` of it.)
    GemanMcClure,
    "gemanmcclure"
);
kernel!(
    /// Welsch (Leclerc): `δ²(1 − exp(−s/δ²))`, bounded by `δ²`.
    Welsch,
    "welsch"
);
kernel!(
    /// Fair: `2δ²(√s/δ − ln(1 + √s/δ))`, weight `1/(1 + √s/δ)`.
    Fair,
    "fair"
);
kernel!(
    /// Tukey's biweight: zero weight beyond `√s = δ`, cost `δ²/3` there.
    Tukey,
    "tukey"
);
kernel!(
    /// Saturated (truncated quadratic): `min(s, δ²)`.
    Saturated,
    "saturated"
);
kernel!(
    /// Dynamic covariance scaling with `Φ = δ²`: the information of an edge with `s > Φ` is
    /// scaled by `(2Φ/(Φ + s))²` (see the module documentation for how this differs from g2o).
    Dcs,
    "dcs"
);

impl Huber {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d = self.delta;
        if s <= d * d {
            [s, 1.0, 0.0]
        } else {
            let r = s.sqrt();
            let w = d / r;
            [2.0 * d * r - d * d, w, -0.5 * w / s]
        }
    }
}

impl PseudoHuber {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d2 = self.delta * self.delta;
        let a = 1.0 + s / d2;
        let r = a.sqrt();
        [2.0 * d2 * (r - 1.0), 1.0 / r, -0.5 / (d2 * a * r)]
    }
}

impl Cauchy {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d2 = self.delta * self.delta;
        let a = 1.0 + s / d2;
        let w = 1.0 / a;
        [d2 * a.ln(), w, -w * w / d2]
    }
}

impl GemanMcClure {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d2 = self.delta * self.delta;
        let a = 1.0 / (d2 + s);
        let w = d2 * d2 * a * a;
        [d2 * s * a, w, -2.0 * w * a]
    }
}

impl Welsch {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d2 = self.delta * self.delta;
        let w = (-s / d2).exp();
        [d2 * (1.0 - w), w, -w / d2]
    }
}

impl Fair {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d = self.delta;
        let r = s.sqrt();
        let a = r / d;
        let w = 1.0 / (1.0 + a);
        // ρ'' = −1/(2δ√s (1 + √s/δ)²), which tends to −∞ at s = 0.
        let second = if r > 0.0 {
            -0.5 * w * w / (d * r)
        } else {
            f64::NEG_INFINITY
        };
        [2.0 * d * d * (a - a.ln_1p()), w, second]
    }
}

impl Tukey {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d2 = self.delta * self.delta;
        if s <= d2 {
            let a = 1.0 - s / d2;
            [d2 * (1.0 - a * a * a) / 3.0, a * a, -2.0 * a / d2]
        } else {
            [d2 / 3.0, 0.0, 0.0]
        }
    }
}

impl Saturated {
    fn eval(&self, s: f64) -> [f64; 3] {
        let d2 = self.delta * self.delta;
        if s <= d2 {
            [s, 1.0, 0.0]
        } else {
            [d2, 0.0, 0.0]
        }
    }
}

impl Dcs {
    fn eval(&self, s: f64) -> [f64; 3] {
        let phi = self.delta * self.delta;
        if s <= phi {
            [s, 1.0, 0.0]
        } else {
            let a = 1.0 / (phi + s);
            let scale = 2.0 * phi * a;
            [
                phi * (3.0 * s - phi) * a,
                scale * scale,
                -2.0 * scale * scale * a,
            ]
        }
    }
}

/// The built-in kernels, by name (what the CLI's `--robust-kernel` takes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelKind {
    /// [`Huber`].
    Huber,
    /// [`PseudoHuber`].
    PseudoHuber,
    /// [`Cauchy`].
    Cauchy,
    /// [`GemanMcClure`].
    GemanMcClure,
    /// [`Welsch`].
    Welsch,
    /// [`Fair`].
    Fair,
    /// [`Tukey`].
    Tukey,
    /// [`Saturated`].
    Saturated,
    /// [`Dcs`].
    Dcs,
}

impl KernelKind {
    /// Every built-in kernel.
    pub const ALL: [KernelKind; 9] = [
        Self::Huber,
        Self::PseudoHuber,
        Self::Cauchy,
        Self::GemanMcClure,
        Self::Welsch,
        Self::Fair,
        Self::Tukey,
        Self::Saturated,
        Self::Dcs,
    ];

    /// The kernel of this kind with width `delta` (whitened error norm units).
    pub fn build(self, delta: f64) -> Arc<dyn RobustKernel> {
        match self {
            Self::Huber => Arc::new(Huber::new(delta)),
            Self::PseudoHuber => Arc::new(PseudoHuber::new(delta)),
            Self::Cauchy => Arc::new(Cauchy::new(delta)),
            Self::GemanMcClure => Arc::new(GemanMcClure::new(delta)),
            Self::Welsch => Arc::new(Welsch::new(delta)),
            Self::Fair => Arc::new(Fair::new(delta)),
            Self::Tukey => Arc::new(Tukey::new(delta)),
            Self::Saturated => Arc::new(Saturated::new(delta)),
            Self::Dcs => Arc::new(Dcs::new(delta)),
        }
    }

    /// The canonical lowercase name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Huber => "huber",
            Self::PseudoHuber => "pseudohuber",
            Self::Cauchy => "cauchy",
            Self::GemanMcClure => "gemanmcclure",
            Self::Welsch => "welsch",
            Self::Fair => "fair",
            Self::Tukey => "tukey",
            Self::Saturated => "saturated",
            Self::Dcs => "dcs",
        }
    }
}

impl std::str::FromStr for KernelKind {
    type Err = String;
    /// A kernel name, case-insensitive, with or without `-` / `_` (g2o's names: `Huber`,
    /// `PseudoHuber`, `Cauchy`, `GemanMcClure`, `Welsch`, `Fair`, `Tukey`, `Saturated`, `DCS`).
    fn from_str(s: &str) -> Result<Self, String> {
        let key: String = s
            .chars()
            .filter(|c| !matches!(c, '-' | '_'))
            .collect::<String>()
            .to_ascii_lowercase();
        Self::ALL
            .into_iter()
            .find(|k| k.as_str() == key)
            .ok_or_else(|| {
                let names: Vec<_> = Self::ALL.iter().map(|k| k.as_str()).collect();
                format!(
                    "unknown robust kernel '{s}': expected one of {}",
                    names.join(", ")
                )
            })
    }
}

/// Parses `NAME[:WIDTH]` (e.g. `cauchy`, `Huber:2.5`) into a kernel; the width defaults to
/// [`DEFAULT_WIDTH`] and must be finite and positive.
pub fn parse_kernel(spec: &str) -> Result<Arc<dyn RobustKernel>, String> {
    let (name, width) = match spec.split_once(':') {
        Some((n, w)) => {
            let w: f64 = w
                .trim()
                .parse()
                .map_err(|_| format!("robust kernel width '{w}' in '{spec}' is not a number"))?;
            (n, w)
        }
        None => (spec, DEFAULT_WIDTH),
    };
    let kind: KernelKind = name.trim().parse()?;
    if !(width.is_finite() && width > 0.0) {
        return Err(format!(
            "robust kernel width must be finite and positive, found {width} in '{spec}'"
        ));
    }
    Ok(kind.build(width))
}
