//! Approximations of s^α (any α in (-2, 2)), each realized as zpk and SOS.
