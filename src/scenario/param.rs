//! Scenario parameters: a fixed value or a distribution (uniform, normal clipped to a range,
//! choice among values), drawn with `rand_distr` from the family's ChaCha stream.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};

/// One parameter of a scenario family.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    Fixed(f64),
    /// Uniform on [lo, hi].
    Uniform {
        lo: f64,
        hi: f64,
    },
    /// Normal(mean, sd) clamped to [lo, hi].
    Normal {
        mean: f64,
        sd: f64,
        lo: f64,
        hi: f64,
    },
    /// One of the values, each equally likely.
    Choice(Vec<f64>),
}

impl Param {
    /// True when the value is drawn (it then gets a `scenario_*` column).
    pub fn is_random(&self) -> bool {
        !matches!(self, Param::Fixed(_))
    }

    /// Smallest and largest value the parameter can take.
    pub fn support(&self) -> (f64, f64) {
        match self {
            Param::Fixed(v) => (*v, *v),
            Param::Uniform { lo, hi } | Param::Normal { lo, hi, .. } => (*lo, *hi),
            Param::Choice(values) => values
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v))),
        }
    }

    /// Draws a value. The number of draws depends only on the kind of parameter, never on an
    /// override, so replicate r sees the same values in every cell.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            Param::Fixed(v) => *v,
            Param::Uniform { lo, hi } => match Uniform::new_inclusive(*lo, *hi) {
                Ok(u) => u.sample(rng),
                Err(_) => *lo,
            },
            Param::Normal { mean, sd, lo, hi } => match Normal::new(*mean, *sd) {
                Ok(n) => n.sample(rng).clamp(*lo, *hi),
                Err(_) => mean.clamp(*lo, *hi),
            },
            Param::Choice(values) => values[rng.random_range(0..values.len())],
        }
    }
}

/// What is wrong with a parameter's value: the problem only; the caller names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ParamProblem(pub String);

/// Bad input: a scenario-family parameter.
impl crate::error::Classify for ParamProblem {
    fn class(&self) -> crate::error::ErrorClass {
        crate::error::ErrorClass::BadInput
    }
}

/// Reads a parameter from a TOML value: a number, `{ uniform = [lo, hi] }`,
/// `{ normal = [mean, sd], clip = [lo, hi] }` or `{ choice = [a, b, ...] }`. Errors are the
/// problem only; the caller names the key.
pub fn parse_param(v: &toml::Value) -> Result<Param, ParamProblem> {
    parse_param_problem(v).map_err(ParamProblem)
}

fn parse_param_problem(v: &toml::Value) -> Result<Param, String> {
    let number = |x: &toml::Value| -> Result<f64, String> {
        let f = match x {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(format!("must be a number, got {}", other.type_str())),
        };
        if f.is_finite() {
            Ok(f)
        } else {
            Err(format!("must be a finite number, got {f}"))
        }
    };
    let numbers = |x: &toml::Value| -> Result<Vec<f64>, String> {
        x.as_array()
            .ok_or_else(|| format!("must be a list of numbers, got {}", x.type_str()))?
            .iter()
            .map(number)
            .collect()
    };
    let pair = |x: &toml::Value, what: &str| -> Result<(f64, f64), String> {
        match numbers(x)?.as_slice() {
            [a, b] => Ok((*a, *b)),
            other => Err(format!("{what} needs exactly two numbers, got {}", other.len())),
        }
    };
    const FORMS: &str =
        "a number, { uniform = [lo, hi] }, { normal = [mean, sd], clip = [lo, hi] } or { choice = [values] }";
    let t = match v {
        toml::Value::Table(t) => t,
        other => {
            return number(other)
                .map(Param::Fixed)
                .map_err(|e| format!("{e}; accepted: {FORMS}"))
        }
    };
    let keys: Vec<&str> = t.keys().map(String::as_str).collect();
    match keys.as_slice() {
        ["uniform"] => {
            let (lo, hi) = pair(&t["uniform"], "uniform")?;
            if lo > hi {
                return Err(format!(
                    "uniform = [{lo}, {hi}]: the lower bound is above the upper one"
                ));
            }
            Ok(Param::Uniform { lo, hi })
        }
        ["normal", "clip"] | ["clip", "normal"] => {
            let (mean, sd) = pair(&t["normal"], "normal")?;
            let (lo, hi) = pair(&t["clip"], "clip")?;
            if sd < 0.0 {
                return Err(format!("normal = [{mean}, {sd}]: the standard deviation must be >= 0"));
            }
            if lo > hi {
                return Err(format!("clip = [{lo}, {hi}]: the lower bound is above the upper one"));
            }
            Ok(Param::Normal { mean, sd, lo, hi })
        }
        ["normal"] => Err("normal needs `clip = [lo, hi]` too (the value is clamped to it)".into()),
        ["choice"] => {
            let values = numbers(&t["choice"])?;
            if values.is_empty() {
                return Err("choice = []: give at least one value".into());
            }
            Ok(Param::Choice(values))
        }
        _ => Err(format!("unknown form {{ {} }}; accepted: {FORMS}", keys.join(", "))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn p(text: &str) -> Result<Param, String> {
        let t: toml::Table = toml::from_str(&format!("x = {text}")).expect("toml");
        parse_param(&t["x"]).map_err(|e| e.0)
    }

    #[test]
    fn forms_parse_and_draw_inside_their_support() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (text, lo, hi) in [
            ("3", 3.0, 3.0),
            ("{ uniform = [1, 2] }", 1.0, 2.0),
            ("{ normal = [0, 5], clip = [-1, 1] }", -1.0, 1.0),
            ("{ choice = [-1, 1] }", -1.0, 1.0),
        ] {
            let param = p(text).expect(text);
            assert_eq!(param.support(), (lo, hi), "{text}");
            for _ in 0..100 {
                let v = param.draw(&mut rng);
                assert!((lo..=hi).contains(&v), "{text}: {v}");
            }
        }
    }

    #[test]
    fn bad_forms_say_what_is_wrong() {
        for (text, needle) in [
            ("{ normal = [0, -1], clip = [0, 1] }", "standard deviation"),
            ("{ choice = [] }", "at least one"),
            ("{ uniform = [2, 1] }", "lower bound"),
            ("{ normal = [0, 1] }", "clip"),
            ("{ gauss = 1 }", "unknown form"),
            ("\"fast\"", "must be a number"),
        ] {
            let e = p(text).expect_err(text);
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
