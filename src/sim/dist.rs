//! Randomisation written in data files: a parameter is either a plain number or a
//! distribution table, e.g. `kp_n_per_m2 = { dist = "lognormal", median = 3e5, sigma = 0.5 }`.
//!
//! Supported: `fixed` (`value`), `uniform` (`min`, `max`), `normal` (`mean`, `std`, optional
//! `min`/`max` truncation by resampling, then clamping), `lognormal` (`median`, `sigma` of
//! the log, optional `min`/`max`). Sampling uses `rand_distr`.

use rand::Rng;
use rand_distr::{Distribution, LogNormal, Normal, Uniform};
use serde::{Deserialize, Serialize};

/// A distribution over one parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "dist", rename_all = "lowercase", deny_unknown_fields)]
pub enum Dist {
    /// Always `value`.
    Fixed {
        /// The value.
        value: f64,
    },
    /// Uniform on `[min, max]`.
    Uniform {
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// Normal, optionally truncated to `[min, max]`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
        /// Optional lower bound.
        #[serde(default)]
        min: Option<f64>,
        /// Optional upper bound.
        #[serde(default)]
        max: Option<f64>,
    },
    /// Log-normal with the given median and log-std, optionally truncated.
    Lognormal {
        /// Median (= exp of the log-mean).
        median: f64,
        /// Standard deviation of the log.
        sigma: f64,
        /// Optional lower bound.
        #[serde(default)]
        min: Option<f64>,
        /// Optional upper bound.
        #[serde(default)]
        max: Option<f64>,
    },
}

/// A parameter in a data file: a number, or a distribution.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Param {
    /// A fixed number.
    Value(f64),
    /// A distribution.
    Dist(Dist),
}

/// The distribution names a data file may use.
pub const DIST_NAMES: [&str; 4] = ["fixed", "uniform", "normal", "lognormal"];

/// What a data file holds where a parameter goes, before it is read as one: kept in `f64` so a
/// NaN stays a NaN (a JSON value, the obvious intermediate, turns it into `null`, which reads as
/// "no bound").
#[derive(Deserialize)]
#[serde(untagged)]
enum RawParam {
    Number(f64),
    Table(std::collections::BTreeMap<String, RawField>),
    Other(serde::de::IgnoredAny),
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RawField {
    Number(f64),
    Text(String),
    Null(()),
}

impl<'de> Deserialize<'de> for Param {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let expected = || format!("expected a number or a table with dist = {}", DIST_NAMES.map(|n| format!("\"{n}\"")).join(" | "));
        // TOML tables and JSON records (with `null` bounds) alike; the distribution's own errors
        // (a missing or unknown field names itself) pass through.
        match RawParam::deserialize(d)? {
            RawParam::Number(v) => Ok(Param::Value(v)),
            RawParam::Table(t) => {
                let name = match t.get("dist") {
                    Some(RawField::Text(n)) => n.clone(),
                    _ => return Err(D::Error::custom(format!("a distribution table needs a `dist` name: {}", expected()))),
                };
                if !DIST_NAMES.contains(&name.as_str()) {
                    return Err(D::Error::custom(format!("unknown distribution \"{name}\": expected one of {}", DIST_NAMES.join(", "))));
                }
                if let Some((k, _)) = t.iter().find(|(_, f)| matches!(f, RawField::Number(v) if v.is_nan())) {
                    return Err(D::Error::custom(format!("dist = \"{name}\": `{k}` is NaN")));
                }
                let json: serde_json::Map<String, serde_json::Value> = t
                    .into_iter()
                    .map(|(k, f)| {
                        let v = match f {
                            RawField::Number(v) => serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, serde_json::Value::Number),
                            RawField::Text(s) => serde_json::Value::String(s),
                            RawField::Null(()) => serde_json::Value::Null,
                        };
                        (k, v)
                    })
                    .collect();
                Dist::deserialize(serde_json::Value::Object(json)).map(Param::Dist).map_err(|e| D::Error::custom(format!("dist = \"{name}\": {e}")))
            }
            RawParam::Other(_) => Err(D::Error::custom(expected())),
        }
    }
}

impl From<f64> for Param {
    fn from(v: f64) -> Self {
        Param::Value(v)
    }
}

impl Param {
    /// Draws a value.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match self {
            Param::Value(v) => *v,
            Param::Dist(d) => d.sample(rng),
        }
    }

    /// The central value (fixed value, mean, median or midpoint), used by ablations that
    /// switch randomisation off.
    pub fn center(&self) -> f64 {
        match self {
            Param::Value(v) => *v,
            Param::Dist(Dist::Fixed { value }) => *value,
            Param::Dist(Dist::Uniform { min, max }) => 0.5 * (min + max),
            Param::Dist(Dist::Normal { mean, .. }) => *mean,
            Param::Dist(Dist::Lognormal { median, .. }) => *median,
        }
    }

    /// The same parameter with its randomisation removed (fixed at [`Param::center`]).
    pub fn fixed(&self) -> Param {
        Param::Value(self.center())
    }

    /// The smallest and largest value the parameter can take (`±inf` when unbounded).
    pub fn support(&self) -> (f64, f64) {
        match self {
            Param::Value(v) | Param::Dist(Dist::Fixed { value: v }) => (*v, *v),
            Param::Dist(Dist::Uniform { min, max }) => (*min, *max),
            Param::Dist(Dist::Normal { min, max, .. }) => (min.unwrap_or(f64::NEG_INFINITY), max.unwrap_or(f64::INFINITY)),
            Param::Dist(Dist::Lognormal { min, max, .. }) => (min.unwrap_or(0.0), max.unwrap_or(f64::INFINITY)),
        }
    }

    /// Checks the parameter's own consistency; returns what is wrong.
    pub fn problem(&self) -> Option<String> {
        let finite = |v: f64, what: &str| (!v.is_finite()).then(|| format!("{what} {v} is not finite"));
        match self {
            Param::Value(v) | Param::Dist(Dist::Fixed { value: v }) => finite(*v, "value"),
            Param::Dist(Dist::Uniform { min, max }) => finite(*min, "min").or_else(|| finite(*max, "max")).or_else(|| (min > max).then(|| format!("empty range: min {min} > max {max}"))),
            Param::Dist(Dist::Normal { mean, std, min, max }) => {
                finite(*mean, "mean").or_else(|| (!(*std >= 0.0 && std.is_finite())).then(|| format!("std {std} must be >= 0"))).or_else(|| bounds_problem(*min, *max))
            }
            Param::Dist(Dist::Lognormal { median, sigma, min, max }) => (!(*median > 0.0 && median.is_finite()))
                .then(|| format!("median {median} must be > 0"))
                .or_else(|| (!(*sigma >= 0.0 && sigma.is_finite())).then(|| format!("sigma {sigma} must be >= 0")))
                .or_else(|| bounds_problem(*min, *max)),
        }
    }
}

/// What is wrong with a truncation's optional bounds: a NaN bound (which every comparison
/// would let through) or an empty range.
fn bounds_problem(min: Option<f64>, max: Option<f64>) -> Option<String> {
    match (min, max) {
        (Some(a), _) if a.is_nan() => Some("min is NaN".into()),
        (_, Some(b)) if b.is_nan() => Some("max is NaN".into()),
        (Some(a), Some(b)) if a > b => Some(format!("empty range: min {a} > max {b}")),
        _ => None,
    }
}

fn truncated<R: Rng + ?Sized>(rng: &mut R, mut draw: impl FnMut(&mut R) -> f64, min: Option<f64>, max: Option<f64>) -> f64 {
    let (lo, hi) = (min.unwrap_or(f64::NEG_INFINITY), max.unwrap_or(f64::INFINITY));
    for _ in 0..64 {
        let v = draw(rng);
        if v >= lo && v <= hi {
            return v;
        }
    }
    draw(rng).clamp(lo, hi)
}

impl Dist {
    /// Draws a value.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        match *self {
            Dist::Fixed { value } => value,
            Dist::Uniform { min, max } => {
                if min == max {
                    min
                } else {
                    Uniform::new_inclusive(min, max).map(|u| u.sample(rng)).unwrap_or(min)
                }
            }
            Dist::Normal { mean, std, min, max } => match Normal::new(mean, std) {
                Ok(n) => truncated(rng, |r| n.sample(r), min, max),
                Err(_) => mean,
            },
            Dist::Lognormal { median, sigma, min, max } => match LogNormal::new(median.ln(), sigma) {
                Ok(n) => truncated(rng, |r| n.sample(r), min, max),
                Err(_) => median,
            },
        }
    }
}
