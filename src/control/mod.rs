//! Control: the PI^λD^μ runtime as it runs in a servo loop (limits, anti-windup, bumpless
//! parameter changes), limiters and the servo cascade's building blocks.
