//! Numerical Grünwald–Letnikov, Riemann–Liouville and Caputo differintegrals of sampled signals.
