//! All integration tests in one binary: each module below was once its own test target. One
//! binary links the library once instead of once per file, which keeps a clean `cargo test`
//! within the disk and the two cores of a CI machine. Run one part with a name filter, e.g.
//! `cargo test --test integration sim_report::`.

mod link_support;
mod support;

mod analysis_accuracy;
mod analysis_frf;
mod analysis_indexes;
mod analysis_props;
mod analysis_step;
mod approx_properties;
mod approx_published;
mod atomic_outputs;
mod bounds;
mod cli_approx;
mod cli_fractional;
mod conform;
mod controller;
mod device_kit;
mod device_kit_golden;
mod differint;
mod doc_paths;
mod frf_cli;
mod gui_app;
mod gui_filters;
mod gui_ident;
mod gui_review;
mod gui_sessions;
mod gui_tune;
mod ident_recovery;
mod link_codec;
mod link_doc;
mod link_inproc;
mod link_pty;
mod link_shaping;
mod lti_connect;
mod lti_margins;
mod lti_matignon;
mod lti_response;
mod module_graph;
mod multisine;
mod plant_frf;
mod plant_model;
mod plant_nonlinear;
mod plant_sensors;
mod report_cli;
mod review;
mod sample_zero;
mod session_cli;
mod session_e2e;
mod session_integrity;
mod session_library;
mod shaping;
mod sim_cli;
mod sim_frf;
mod sim_link;
mod sim_loops;
mod sim_modes;
mod sim_report;
mod sim_stabilization;
mod special_functions;
mod sweep_cli;
mod tune_agreement;
mod tune_cli;
mod tune_run;
