//! The live bench console (feature `gui`): an eframe/egui thin client over the link's client
//! API.
