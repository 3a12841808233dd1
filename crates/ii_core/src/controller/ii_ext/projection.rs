//! The anti-windup's projection: x4 kept smoothly within the row's voltage limit (the
//! `ii_ext` module's doc gives the design).

use crate::real::Real;

/// The anti-windup's layer, as a fraction of u_max: x4 slows down towards the limit over its
/// last 1 %.
pub const AW_LAYER: f64 = 0.01;

/// The anti-windup's x4' from the law's v: v itself where x4 is farther than the layer
/// `AW_LAYER·u_max` from the limit that v pushes towards (and wherever v points inward);
/// within the layer v scaled by the room left, `room/layer`, which reaches 0 on the limit
/// and turns negative beyond it (an integration error there is pulled back). Continuous in
/// x4 and v, so the step control sees no switch. A NaN v stays NaN; with u_max = ∞ it is
/// v bit for bit (the room is never less than the layer).
#[inline(always)]
pub(super) fn project<T: Real>(x4: T, v: T, u_max: T) -> T {
    let zero = T::splat(0.0);
    let room = T::select(zero.lt(v), u_max - x4, u_max + x4);
    let layer = u_max * T::splat(AW_LAYER);
    T::select(room.lt(layer), v * (room / layer), v)
}
