//! Parsing and validating the values users type: angles (`45` degrees, `0.7rad`),
//! points `X,Y,Z`, finite and positive numbers. Every error names the value.

use cinedome_coverage::geometry::Vec3;

use crate::error::{OperatorError, Result};

/// Parse an angle: degrees by default (`45`, `-45.5`, `45deg`), radians with a `rad`
/// suffix (`0.7rad`). Returns radians.
///
/// ```
/// # use cinedome_operator::parse::angle;
/// assert!((angle("polar", "90").unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
/// assert!((angle("polar", "0.7rad").unwrap() - 0.7).abs() < 1e-15);
/// assert!(angle("polar", "nan").is_err());
/// ```
pub fn angle(name: &str, text: &str) -> Result<f64> {
    let t = text.trim();
    let (number, radians) = if let Some(n) = t.strip_suffix("rad") {
        (n, true)
    } else if let Some(n) = t.strip_suffix("deg") {
        (n, false)
    } else if let Some(n) = t.strip_suffix('°') {
        (n, false)
    } else {
        (t, false)
    };
    let v = finite(name, number)?;
    Ok(if radians { v } else { v.to_radians() })
}

/// Parse a finite number.
pub fn finite(name: &str, text: &str) -> Result<f64> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| OperatorError::invalid(name, format!("{text:?} is not a number")))?;
    check_finite(name, v)
}

/// Parse a number > 0.
pub fn positive(name: &str, text: &str) -> Result<f64> {
    check_positive(name, finite(name, text)?)
}

/// Parse a number ≥ 0.
pub fn non_negative(name: &str, text: &str) -> Result<f64> {
    check_non_negative(name, finite(name, text)?)
}

/// Refuse NaN and infinities.
pub fn check_finite(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(OperatorError::invalid(name, format!("must be finite, got {v}")))
    }
}

/// Refuse values ≤ 0 (and NaN).
pub fn check_positive(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(OperatorError::invalid(name, format!("must be > 0 and finite, got {v}")))
    }
}

/// Refuse values < 0 (and NaN).
pub fn check_non_negative(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(OperatorError::invalid(name, format!("must be ≥ 0 and finite, got {v}")))
    }
}

/// Parse a point `X,Y,Z` (metres, world ENU frame).
pub fn point(name: &str, text: &str) -> Result<Vec3> {
    let parts: Vec<&str> = text.split(',').collect();
    if parts.len() != 3 {
        return Err(OperatorError::invalid(
            name,
            format!("{text:?} is not X,Y,Z (three comma-separated numbers)"),
        ));
    }
    let axes = ["x", "y", "z"];
    let mut v = [0.0; 3];
    for (k, part) in parts.iter().enumerate() {
        v[k] = finite(&format!("{name}.{}", axes[k]), part)?;
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// Refuse a vector with a non-finite component.
pub fn check_point(name: &str, v: &Vec3) -> Result<()> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(OperatorError::invalid(name, format!("must be finite, got {v:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn angles_in_degrees_and_radians() {
        assert!((angle("a", "45").unwrap() - PI / 4.0).abs() < 1e-15);
        assert!((angle("a", "-45").unwrap() + PI / 4.0).abs() < 1e-15);
        assert!((angle("a", "180deg").unwrap() - PI).abs() < 1e-15);
        assert!((angle("a", "0.7rad").unwrap() - 0.7).abs() < 1e-15);
        assert!((angle("a", " 1.5 rad").unwrap() - 1.5).abs() < 1e-15);
    }

    #[test]
    fn bad_angles_name_the_value() {
        for bad in ["", "rad", "abc", "nan", "inf", "NaNrad", "4 5"] {
            let e = angle("polar", bad).unwrap_err().to_string();
            assert!(e.contains("polar"), "{bad:?}: {e}");
        }
    }

    #[test]
    fn points() {
        assert_eq!(point("center", "1,2.5,-3").unwrap(), Vec3::new(1.0, 2.5, -3.0));
        let e = point("center", "1,2").unwrap_err().to_string();
        assert!(e.contains("center") && e.contains("X,Y,Z"), "{e}");
        let e = point("center", "1,NaN,3").unwrap_err().to_string();
        assert!(e.contains("center.y"), "{e}");
    }

    #[test]
    fn positive_numbers() {
        assert!((positive("sigma", "2.2").unwrap() - 2.2).abs() < 1e-15);
        for bad in ["0", "-1", "nan", "inf", "x"] {
            let e = positive("sigma", bad).unwrap_err().to_string();
            assert!(e.contains("sigma"), "{bad}: {e}");
        }
        assert!(non_negative("a", "0").is_ok());
        assert!(non_negative("a", "-0.1").is_err());
    }
}
