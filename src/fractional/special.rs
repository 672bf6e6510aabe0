//! Special functions: Gamma, Beta, Mittag-Leffler E_{α,β}(z) for real and complex z.
