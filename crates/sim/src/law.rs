//! The control laws by name, as the command line and the scenario files spell them.
//!
//! | name | law | paper |
//! | --- | --- | --- |
//! | `lloyd` | κ(c_i − p_i), no feed-forward | continuous Lloyd, eq 16 |
//! | `tvd-d0` | κ(c_i − p_i) + ∂c_i/∂t | eq 20 with n = 0 |
//! | `tvd-d1` | eq 27 (one hop of ∂C/∂P) | eq 20 with n = 1 |
//! | `tvd-dn` | n hops of the Neumann series (`tvd-dn:3`, or `--hops 3`) | eq 20 |
//! | `tvd-c` | the centralized inverse | eq 19 |
//! | `tvd-d1-tangent` | eq 27 with the ∂C/∂P correction projected on the tangent plane | ours |

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// A control law of the paper (or our tangent variant of TVD-D1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LawChoice {
    Lloyd,
    TvdD0,
    TvdD1,
    TvdDn { hops: u32 },
    TvdC,
    TvdD1Tangent,
}

impl LawChoice {
    /// Every law, with `tvd-dn` at two hops.
    pub const ALL: [LawChoice; 6] = [
        LawChoice::Lloyd,
        LawChoice::TvdD0,
        LawChoice::TvdD1,
        LawChoice::TvdDn { hops: 2 },
        LawChoice::TvdC,
        LawChoice::TvdD1Tangent,
    ];

    /// Parse a law name; `hops` is used by `tvd-dn` when the name does not carry it
    /// (`tvd-dn:3` does).
    pub fn parse_with_hops(name: &str, hops: Option<u32>) -> Result<Self, SimError> {
        let name = name.trim();
        let (base, inline_hops) = match name.split_once(':') {
            Some((b, h)) => {
                let h: u32 = h.parse().map_err(|_| {
                    SimError::Scenario(format!("law `{name}`: hops after `:` must be an integer"))
                })?;
                (b, Some(h))
            }
            None => (name, None),
        };
        let law = match base {
            "lloyd" => LawChoice::Lloyd,
            "tvd-d0" => LawChoice::TvdD0,
            "tvd-d1" => LawChoice::TvdD1,
            "tvd-dn" => {
                let hops = inline_hops.or(hops).unwrap_or(2);
                if hops == 0 || hops > 16 {
                    return Err(SimError::Scenario(format!(
                        "law tvd-dn: hops must be in 1..=16, got {hops}"
                    )));
                }
                LawChoice::TvdDn { hops }
            }
            "tvd-c" => LawChoice::TvdC,
            "tvd-d1-tangent" => LawChoice::TvdD1Tangent,
            other => {
                return Err(SimError::Scenario(format!(
                    "unknown law `{other}`: expected one of lloyd, tvd-d0, tvd-d1, tvd-dn, \
                     tvd-c, tvd-d1-tangent"
                )));
            }
        };
        if inline_hops.is_some() && !matches!(law, LawChoice::TvdDn { .. }) {
            return Err(SimError::Scenario(format!("law `{name}`: only tvd-dn takes hops")));
        }
        Ok(law)
    }

    /// The base name (`tvd-dn` without its hops).
    pub fn base_name(&self) -> &'static str {
        match self {
            LawChoice::Lloyd => "lloyd",
            LawChoice::TvdD0 => "tvd-d0",
            LawChoice::TvdD1 => "tvd-d1",
            LawChoice::TvdDn { .. } => "tvd-dn",
            LawChoice::TvdC => "tvd-c",
            LawChoice::TvdD1Tangent => "tvd-d1-tangent",
        }
    }

    /// Whether the law uses the Jacobian blocks ∂c_i/∂p (eqs 22–26).
    pub fn needs_jacobian(&self) -> bool {
        matches!(
            self,
            LawChoice::TvdD1 | LawChoice::TvdDn { .. } | LawChoice::TvdC | LawChoice::TvdD1Tangent
        )
    }

    /// Whether the law feeds ∂c_i/∂t forward (eq 21); Lloyd does not.
    pub fn needs_time_derivative(&self) -> bool {
        !matches!(self, LawChoice::Lloyd)
    }
}

impl fmt::Display for LawChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LawChoice::TvdDn { hops } => write!(f, "tvd-dn:{hops}"),
            other => f.write_str(other.base_name()),
        }
    }
}

impl FromStr for LawChoice {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        LawChoice::parse_with_hops(s, None)
    }
}

impl Serialize for LawChoice {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for LawChoice {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// Parse a comma-separated list such as `lloyd,tvd-d0,tvd-dn:3`.
pub fn parse_list(list: &str, hops: Option<u32>) -> Result<Vec<LawChoice>, SimError> {
    let laws: Vec<LawChoice> = list
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| LawChoice::parse_with_hops(s, hops))
        .collect::<Result<_, _>>()?;
    if laws.is_empty() {
        return Err(SimError::Scenario("the list of laws to compare is empty".into()));
    }
    Ok(laws)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for law in LawChoice::ALL {
            let back: LawChoice = law.to_string().parse().unwrap();
            assert_eq!(back, law);
        }
        assert_eq!(
            LawChoice::parse_with_hops("tvd-dn", Some(4)).unwrap(),
            LawChoice::TvdDn { hops: 4 }
        );
        assert_eq!("tvd-dn:3".parse::<LawChoice>().unwrap(), LawChoice::TvdDn { hops: 3 });
    }

    #[test]
    fn bad_names_are_explained() {
        let e = "tvd-d2".parse::<LawChoice>().unwrap_err().to_string();
        assert!(e.contains("unknown law") && e.contains("tvd-d1-tangent"), "{e}");
        assert!("tvd-dn:0".parse::<LawChoice>().is_err());
        assert!("tvd-dn:x".parse::<LawChoice>().is_err());
        assert!("lloyd:2".parse::<LawChoice>().is_err());
        assert!(parse_list(" , ", None).is_err());
        assert_eq!(parse_list("lloyd, tvd-d1", None).unwrap().len(), 2);
    }
}
