//! Range checks for settings.
//!
//! Every numeric setting of vpush has an interval it must lie in: finite always, positive where a zero or a
//! negative value means nothing, and bounded above where the bound is physical (a shelf is not a kilometre
//! wide) or a budget (a step count that would run for days). The bounds are generous, so that every sensible
//! experiment passes; what they refuse is what would panic a geometry library, hang a loop or abort an
//! allocation. Each config type checks its fields with these functions once, when it is built or read, and
//! the message names the setting, the value and the interval.

use std::fmt::Display;

/// A setting outside its interval: which one (its TOML path, or the flag), and the one-line message.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct SettingError {
    setting: String,
    message: String,
}

impl SettingError {
    /// An error about `setting` with a message of the caller's (for rules that are not a plain interval).
    pub fn new(setting: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            setting: setting.into(),
            message: message.into(),
        }
    }

    /// The setting that is wrong, as its TOML path (`camera.width`, `map.x_range_m[0]`) or flag.
    pub fn setting(&self) -> &str {
        &self.setting
    }
}

/// A number a setting can be.
pub trait SettingValue: Copy + Display {
    /// The value as `f64`, for comparison.
    fn as_f64(self) -> f64;
}

macro_rules! setting_value {
    ($($t:ty),*) => {$(
        impl SettingValue for $t {
            fn as_f64(self) -> f64 {
                self as f64
            }
        }
    )*};
}
setting_value!(f32, f64, u8, u16, u32, u64, usize, i32, i64);

/// `value` must be finite and in `[min, max]`.
pub fn check<T: SettingValue>(name: &str, value: T, min: T, max: T) -> Result<(), SettingError> {
    let v = value.as_f64();
    if v.is_finite() && v >= min.as_f64() && v <= max.as_f64() {
        Ok(())
    } else {
        Err(SettingError::new(
            name,
            format!(
                "{name} = {value} is out of range: it must be a finite number in [{min}, {max}]"
            ),
        ))
    }
}

/// `value` must be finite, above `min` (exclusive) and at most `max`: for settings where zero is meaningless
/// but any small positive value is fine.
pub fn check_positive<T: SettingValue>(name: &str, value: T, max: T) -> Result<(), SettingError> {
    let v = value.as_f64();
    if v.is_finite() && v > 0.0 && v <= max.as_f64() {
        Ok(())
    } else {
        Err(SettingError::new(
            name,
            format!("{name} = {value} is out of range: it must be a finite number in (0, {max}]"),
        ))
    }
}

/// An interval setting `[lo, hi]`: both ends in `[min, max]` and `lo < hi` (or `lo <= hi` when `allow_point`).
pub fn check_interval<T: SettingValue>(
    name: &str,
    interval: [T; 2],
    min: T,
    max: T,
    allow_point: bool,
) -> Result<(), SettingError> {
    let [lo, hi] = interval;
    check(&format!("{name}[0]"), lo, min, max)?;
    check(&format!("{name}[1]"), hi, min, max)?;
    let ordered = if allow_point {
        lo.as_f64() <= hi.as_f64()
    } else {
        lo.as_f64() < hi.as_f64()
    };
    if ordered {
        Ok(())
    } else {
        Err(SettingError::new(
            name,
            format!(
                "{name} = [{lo}, {hi}] must have min {} max",
                if allow_point { "<=" } else { "<" }
            ),
        ))
    }
}

/// Every entry of `values` with [`check`].
pub fn check_each<T: SettingValue>(
    name: &str,
    values: &[T],
    min: T,
    max: T,
) -> Result<(), SettingError> {
    for (i, v) in values.iter().enumerate() {
        check(&format!("{name}[{i}]"), *v, min, max)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_infinity_and_out_of_range_values_are_refused_with_name_and_interval() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0, 2.0] {
            let message = check("physics.friction", bad, 0.0, 1.5).expect_err("refused");
            assert!(
                message.to_string().contains("physics.friction"),
                "{message}"
            );
            assert!(message.to_string().contains("[0, 1.5]"), "{message}");
        }
        assert!(check("physics.friction", 0.5f32, 0.0, 1.5).is_ok());
        assert!(check("physics.friction", 1.5f32, 0.0, 1.5).is_ok());
    }

    #[test]
    fn positive_settings_refuse_zero() {
        assert!(check_positive("timestep_s", 0.0f32, 1.0).is_err());
        assert!(check_positive("timestep_s", 1e-9f32, 1.0).is_ok());
        assert!(check_positive("count", 0usize, 10).is_err());
    }

    #[test]
    fn intervals_need_order_and_bounds() {
        assert!(check_interval("x_m", [0.0f32, 1.0], -10.0, 10.0, false).is_ok());
        assert!(check_interval("x_m", [1.0f32, 1.0], -10.0, 10.0, false).is_err());
        assert!(check_interval("x_m", [1.0f32, 1.0], -10.0, 10.0, true).is_ok());
        assert!(check_interval("x_m", [-1e30f32, 1e30], -10.0, 10.0, false).is_err());
    }
}
