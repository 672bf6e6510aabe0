//! The two gimbal axes, traverse (yaw) and elevation (pitch): one type for the plant model, the
//! simulated servo unit, the wire protocol (where it is a byte, 0 or 1) and the GUI.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// One of the two independent axes of the gimbal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// The vertical (yaw) axis; sees the base yaw rate. Wire byte 0.
    Traverse = 0,
    /// The horizontal (pitch) axis carrying the optics and the gyroscope; sees the base pitch rate.
    /// Wire byte 1.
    Elevation = 1,
}

impl Axis {
    /// Both axes, traverse first (wire order).
    pub const ALL: [Axis; 2] = [Axis::Traverse, Axis::Elevation];

    /// The axis for a wire byte (0 traverse, 1 elevation).
    pub fn from_u8(v: u8) -> Option<Axis> {
        match v {
            0 => Some(Axis::Traverse),
            1 => Some(Axis::Elevation),
            _ => None,
        }
    }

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

    #[test]
    fn wire_bytes_round_trip() {
        for a in Axis::ALL {
            assert_eq!(Axis::from_u8(a as u8), Some(a));
        }
        assert_eq!(Axis::from_u8(2), None);
    }
}
