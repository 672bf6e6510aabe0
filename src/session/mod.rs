//! Sessions: crash-safe recording of everything received, reading and recovery, replay and
//! export.
