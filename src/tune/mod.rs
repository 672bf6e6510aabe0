//! Optimal tuning of the speed controller (issue 10): the gains and orders of the PI^λD^μ speed
//! loop chosen by minimising a cost over a box of allowed values, as the thesis did with MATLAB's
//! `ga` and `GlobalSearch`.

pub mod optim;
