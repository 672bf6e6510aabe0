//! Which gimbal axis a model describes: traverse (yaw) or elevation (pitch).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// One of the two independent axes of the gimbal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// The vertical (yaw) axis; sees the base yaw rate.
    Traverse,
    /// The horizontal (pitch) axis carrying the optics and the gyroscope; sees the base pitch rate.
    Elevation,
}

impl Axis {
    /// Both axes, traverse first.
    pub const ALL: [Axis; 2] = [Axis::Traverse, Axis::Elevation];

    /// The lower-case name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Traverse => "traverse",
            Axis::Elevation => "elevation",
        }
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Axis {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "traverse" => Ok(Axis::Traverse),
            "elevation" => Ok(Axis::Elevation),
            _ => Err(Error::param(
                "axis",
                format!("{s:?}"),
                "\"traverse\" or \"elevation\"",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for a in Axis::ALL {
            assert_eq!(a.to_string().parse::<Axis>().unwrap(), a);
        }
        assert_eq!("Elevation".parse::<Axis>().unwrap(), Axis::Elevation);
        let e = "roll".parse::<Axis>().unwrap_err().to_string();
        assert!(e.contains("axis") && e.contains("roll"), "{e}");
    }
}
