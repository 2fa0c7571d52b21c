//! Hyperparameters checked once, in one pattern for every crate (after linfa's `ParamGuard`):
//! a parameter struct implements [`ParamGuard`], whose `check` gives the checked parameters or
//! a [`ParamError`] naming the first parameter out of its range, its value and what it needs.
//! What takes checked parameters (a fit, a constructor) does not check them again.

use std::fmt::Display;

/// A hyperparameter outside its domain.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("parameter {name} = {value}: {needs}")]
pub struct ParamError {
    /// The parameter (or parameters, comma-separated, when a rule ties several).
    pub name: String,
    /// Its value as given.
    pub value: String,
    /// What it needs.
    pub needs: String,
}

impl ParamError {
    /// A parameter `name` whose `value` is not what it `needs`.
    pub fn new(name: impl Into<String>, value: impl Display, needs: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            value: value.to_string(),
            needs: needs.into(),
        }
    }
}

/// Parameters that are checked once before use.
pub trait ParamGuard {
    /// What a successful check gives: a type only `check` makes (learn's `ValidSvmParams`), or
    /// the parameters themselves for structs their users take as they are.
    type Checked;

    /// Every parameter in its range, or the first that is not.
    fn check(&self) -> Result<Self::Checked, ParamError>;
}

/// `value` is finite and >= 0.
pub fn non_negative(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(name, value, "must be finite and >= 0"))
    }
}

/// `value` is finite and > 0.
pub fn positive(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(name, value, "must be finite and > 0"))
    }
}

/// `value` lies in `range` (integers: counts, milliseconds).
pub fn within<T>(name: &str, value: T, range: std::ops::RangeInclusive<T>) -> Result<(), ParamError>
where
    T: PartialOrd + Display,
{
    if range.contains(&value) {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            &value,
            format!("must be {} to {}", range.start(), range.end()),
        ))
    }
}

/// `value` is at least `min` (integers: counts).
pub fn at_least<T>(name: &str, value: T, min: T) -> Result<(), ParamError>
where
    T: PartialOrd + Display,
{
    if value >= min {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            &value,
            format!("must be at least {min}"),
        ))
    }
}

impl crate::Classify for ParamError {
    /// A parameter out of its range is bad input.
    fn kind(&self) -> crate::Kind {
        crate::Kind::BadInput
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_parameter_its_value_and_what_it_needs() {
        assert!(positive("sigma", 15.0).is_ok());
        let e = positive("sigma", -1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter sigma = -1: must be finite and > 0"
        );
        assert!(positive("lambda", f64::NAN).is_err());
        assert!(positive("lambda", 0.0).is_err());
    }
}
