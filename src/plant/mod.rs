//! Plant: the gimbal axis model (inertia, delay, bi-quads, torque loop), its sensors,
//! nonlinearities and disturbances, discretized exactly.
