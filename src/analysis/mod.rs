//! Analyses of measured or simulated data: FRF estimation, step metrics, performance indexes,
//! stabilization and tracking accuracies. Library functions shared by the CLI, the tests and
//! the GUI.
