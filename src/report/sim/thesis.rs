//! The thesis's controllers and published figures: reference data, typed in from the thesis
//! (table numbers beside each), never computed.

/// Which pair of tables a controller comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Set {
    /// Simulation-optimal gains, tables 6.1 (traverse) and 6.2 (elevation).
    SimOptimal,
    /// Hand-tuned hardware gains, tables 7.4 (traverse) and 7.5 (elevation).
    HandTuned,
}

/// One controller of the thesis as a `--controller` SPEC per axis. PI^λ by Muir's
/// recursive Tustin, N = 5, as the thesis used in chapter 6 (and, with unstated order, on
/// the hardware, 6.3/7.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Controller {
    pub set: Set,
    /// "FOC" or "IOC".
    pub kind: &'static str,
    /// The table of each axis, e.g. ("6.1", "6.2").
    pub tables: (&'static str, &'static str),
    pub traverse: &'static str,
    pub elevation: &'static str,
}

impl Controller {
    /// The SPEC of `axis`.
    pub fn spec(&self, axis: crate::plant::Axis) -> &'static str {
        match axis {
            crate::plant::Axis::Traverse => self.traverse,
            crate::plant::Axis::Elevation => self.elevation,
        }
    }

    /// "table 6.1 FOC" for the traverse, "table 6.2 FOC" for the elevation.
    pub fn label(&self, axis: crate::plant::Axis) -> String {
        let t = match axis {
            crate::plant::Axis::Traverse => self.tables.0,
            crate::plant::Axis::Elevation => self.tables.1,
        };
        format!("table {t} {}", self.kind)
    }

    /// "sim-optimal FOC, tables 6.1/6.2".
    pub fn name(&self) -> String {
        let set = match self.set {
            Set::SimOptimal => "sim-optimal",
            Set::HandTuned => "hand-tuned",
        };
        format!(
            "{set} {}, tables {}/{}",
            self.kind, self.tables.0, self.tables.1
        )
    }
}

/// Tables 6.1/6.2 (the GA's optimum of ITSE) and 7.4/7.5 (tuned by hand on the hardware).
pub const CONTROLLERS: [Controller; 4] = [
    Controller {
        set: Set::SimOptimal,
        kind: "FOC",
        tables: ("6.1", "6.2"),
        traverse: "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5",
        elevation: "fopid:kp=0.4141,ki=14.5674,lambda=-0.9481,method=muir,order=5",
    },
    Controller {
        set: Set::SimOptimal,
        kind: "IOC",
        tables: ("6.1", "6.2"),
        traverse: "pi:kp=0.6562,ki=19.998",
        elevation: "pi:kp=0.4111,ki=19.9922",
    },
    Controller {
        set: Set::HandTuned,
        kind: "FOC",
        tables: ("7.4", "7.5"),
        traverse: "fopid:kp=0.11,ki=50,lambda=-0.9,method=muir,order=5",
        elevation: "fopid:kp=0.18,ki=40,lambda=-0.9,method=muir,order=5",
    },
    Controller {
        set: Set::HandTuned,
        kind: "IOC",
        tables: ("7.4", "7.5"),
        traverse: "pi:kp=0.12,ki=5",
        elevation: "pi:kp=0.13,ki=30",
    },
];

/// How much more the IOC overshoots than the FOC, % (thesis 6.2, text under figures
/// 6.1/6.2: "approximately %11.8 more overshoot"; under 6.3/6.4: "%28.3 bigger").
pub const IOC_EXTRA_OVERSHOOT_PCT: (f64, f64) = (11.8, 28.3);

/// Table 7.7, measured stabilization accuracy (mrad) under the table 7.6 base motion:
/// (given disturbance, axis, FOC, IOC).
pub const STABILIZATION_MRAD: [(&str, crate::plant::Axis, f64, f64); 4] = [
    ("yaw only", crate::plant::Axis::Traverse, 0.402, 0.728),
    ("pitch only", crate::plant::Axis::Elevation, 0.159, 0.473),
    ("all", crate::plant::Axis::Traverse, 0.442, 0.843),
    ("all", crate::plant::Axis::Elevation, 0.147, 0.434),
];

/// One table: (frequency Hz, FOC mrad, IOC mrad) per row.
pub type DisturbanceTable = [(f64, f64, f64); 5];

/// Tables 6.3 (traverse) and 6.4 (elevation), simulated disturbance rejection (mrad):
/// (frequency Hz, FOC, IOC). Both tables are captioned "Elevation Axis" in the thesis; its
/// text puts 6.3 on the traverse.
pub const DISTURBANCE_MRAD: [(crate::plant::Axis, DisturbanceTable); 2] = [
    (
        crate::plant::Axis::Traverse,
        [
            (5.0, 0.266, 0.294),
            (10.0, 0.182, 0.186),
            (20.0, 0.130, 0.134),
            (30.0, 0.109, 0.113),
            (40.0, 0.117, 0.118),
        ],
    ),
    (
        crate::plant::Axis::Elevation,
        [
            (5.0, 0.125, 0.146),
            (10.0, 0.082, 0.091),
            (20.0, 0.056, 0.059),
            (30.0, 0.060, 0.062),
            (40.0, 0.126, 0.125),
        ],
    ),
];
