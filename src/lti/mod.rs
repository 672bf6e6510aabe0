//! Linear time-invariant systems: transfer functions held as zeros/poles/gain and as
//! second-order sections, frequency response, connections, time responses, discretization,
//! stability and margins.
