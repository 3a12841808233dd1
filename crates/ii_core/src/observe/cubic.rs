//! The cubic Hermite interpolant of x1 over one step, on which the observer's metrics are
//! exact: the range of its Bernstein control points (the quiet test), whether it is monotone,
//! its values, integral, extrema and level crossings.

/// `1/3`, for the Bernstein control points of `TrajectoryObserver::quiet_metrics`.
pub(crate) const THIRD: f64 = 1.0 / 3.0;

/// The range of the Bernstein control points of the cubic Hermite interpolant on [0, 1] with
/// end values `p0`, `p1` and scaled slopes `m0`, `m1`, which contains the cubic; `None` when a
/// control point is not finite. `LaneMetrics::quiet` computes the same, in the same order.
#[inline(always)]
pub(super) fn hull(p0: f64, p1: f64, m0: f64, m1: f64) -> Option<(f64, f64)> {
    let (b1, b2) = (p0 + m0 * THIRD, p1 - m1 * THIRD);
    if !(b1 - b2).is_finite() {
        return None;
    }
    Some((p0.min(p1).min(b1.min(b2)), p0.max(p1).max(b1.max(b2))))
}

/// Whether the cubic Hermite interpolant of [`hull`] is monotone on [0, 1]: so it is where the
/// differences of its Bernstein control points (m0/3, p1 − p0 − (m0 + m1)/3, m1/3) share a
/// sign, for they are the Bernstein coefficients of its derivative (over 3). False for NaN.
#[inline(always)]
pub(super) fn monotone(p0: f64, p1: f64, m0: f64, m1: f64) -> bool {
    let d1 = 3.0 * (p1 - p0) - m0 - m1;
    (m0 >= 0.0 && d1 >= 0.0 && m1 >= 0.0) || (m0 <= 0.0 && d1 <= 0.0 && m1 <= 0.0)
}

/// The step of [`Cubic::solve`] that ends its search for a root of x1, whose position the
/// IAE needs only to about its square root, and for a crossing of the settling band, whose
/// position is the settling time.
pub(super) const ROOT_TOL: f64 = 1e-8;
pub(super) const CROSSING_TOL: f64 = 1e-15;

/// `a·s³ + b·s² + c·s + d` on `[0, 1]`.
pub(super) struct Cubic {
    pub(super) a: f64,
    pub(super) b: f64,
    pub(super) c: f64,
    pub(super) d: f64,
}

impl Cubic {
    #[inline]
    pub(super) fn at(&self, s: f64) -> f64 {
        ((self.a * s + self.b) * s + self.c) * s + self.d
    }

    /// ∫₀ˢ p.
    #[inline]
    pub(super) fn integral(&self, s: f64) -> f64 {
        (((self.a / 4.0 * s + self.b / 3.0) * s + self.c / 2.0) * s + self.d) * s
    }

    #[inline]
    pub(super) fn slope(&self, s: f64) -> f64 {
        (3.0 * self.a * s + 2.0 * self.b) * s + self.c
    }

    /// The `s` in `[lo, hi]` where `p(s) = target`, for an interval on which `p − target`
    /// changes sign once (no extremum inside), given with `p` at both ends: Newton steps from
    /// the chord's crossing (exact for a straight line), kept inside the shrinking bracket, a
    /// bisection whenever a step would leave it; done when a step or the bracket is at most
    /// `tol`. At a simple root Newton converges quadratically, so a last step of `tol` leaves
    /// an error of about `tol²`.
    pub(super) fn solve(&self, lo: (f64, f64), hi: (f64, f64), target: f64, tol: f64) -> f64 {
        let ((mut lo, f_lo), (mut hi, f_hi)) = ((lo.0, lo.1 - target), (hi.0, hi.1 - target));
        let rising = f_lo < 0.0;
        let chord = lo + (hi - lo) * (f_lo / (f_lo - f_hi));
        // NaN (equal ends) fails both tests and bisects.
        let mut s = if chord > lo && chord < hi {
            chord
        } else {
            0.5 * (lo + hi)
        };
        for _ in 0..100 {
            let f = self.at(s) - target;
            if f == 0.0 {
                return s;
            }
            if (f < 0.0) == rising {
                lo = s;
            } else {
                hi = s;
            }
            let newton = s - f / self.slope(s);
            let next = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if (next - s).abs() <= tol || hi - lo <= tol {
                return next;
            }
            s = next;
        }
        s
    }

    /// Roots of the derivative inside (0, 1), in increasing order.
    pub(super) fn extrema(&self) -> impl Iterator<Item = f64> {
        // p'(s) = 3a·s² + 2b·s + c
        let (qa, qb, qc) = (3.0 * self.a, 2.0 * self.b, self.c);
        let mut r = [f64::NAN; 2];
        let scale = qa.abs().max(qb.abs()).max(qc.abs());
        if scale > 0.0 {
            if qa.abs() <= 1e-12 * scale {
                if qb != 0.0 {
                    r[0] = -qc / qb;
                }
            } else {
                let disc = qb * qb - 4.0 * qa * qc;
                if disc >= 0.0 {
                    // Numerically stable pair of roots.
                    let q = -0.5 * (qb + qb.signum() * disc.sqrt());
                    let (r1, r2) = if q != 0.0 {
                        (q / qa, qc / q)
                    } else {
                        (0.0, 0.0)
                    };
                    r = if r1 <= r2 { [r1, r2] } else { [r2, r1] };
                }
            }
        }
        r.into_iter().filter(|s| *s > 0.0 && *s < 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::{hull, monotone, Cubic, CROSSING_TOL, ROOT_TOL};
    use proptest::prelude::*;

    proptest! {
        /// The quiet test's range holds the cubic, as the convex hull property promises (up
        /// to rounding in the evaluation).
        #[test]
        fn the_hull_contains_the_cubic(
            p0 in -1.0f64..1.0,
            p1 in -1.0f64..1.0,
            m0 in -3.0f64..3.0,
            m1 in -3.0f64..3.0,
        ) {
            let (lo, hi) = hull(p0, p1, m0, m1).unwrap();
            let c = Cubic {
                a: 2.0 * p0 + m0 - 2.0 * p1 + m1,
                b: -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
                c: m0,
                d: p0,
            };
            let mut seen = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..=1000 {
                let v = c.at(i as f64 / 1000.0);
                prop_assert!(v >= lo - 1e-14 && v <= hi + 1e-14, "{v} outside [{lo}, {hi}]");
                seen = (seen.0.min(v), seen.1.max(v));
            }
            // And it is not loose where the cubic is monotone: the hull is then its ends.
            let monotone = |a: f64, b: f64, c: f64| (a <= b && b <= c) || (a >= b && b >= c);
            let (b1, b2) = (p0 + m0 / 3.0, p1 - m1 / 3.0);
            if monotone(p0, b1, b2) && monotone(b1, b2, p1) {
                prop_assert!((lo - seen.0).abs() < 1e-12 && (hi - seen.1).abs() < 1e-12);
            }
        }
    }

    proptest! {
        /// Where `monotone` says so, the cubic has no interior extremum: sampled densely it
        /// never turns (up to rounding), and `Cubic::extrema` finds nothing that matters.
        #[test]
        fn monotone_cubics_do_not_turn(
            p0 in -1.0f64..1.0,
            m0 in 0.0f64..3.0,
            m1 in 0.0f64..3.0,
            d in 0.0f64..3.0,
            falling: bool,
        ) {
            // Rising with Bernstein differences m0/3, d/3, m1/3; or its mirror image.
            let p1 = p0 + (m0 + m1 + d) / 3.0;
            let sign = if falling { -1.0 } else { 1.0 };
            let (p0, p1, m0, m1) = (sign * p0, sign * p1, sign * m0, sign * m1);
            prop_assume!(monotone(p0, p1, m0, m1));
            let c = Cubic {
                a: 2.0 * p0 + m0 - 2.0 * p1 + m1,
                b: -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
                c: m0,
                d: p0,
            };
            let rising = p1 >= p0;
            let mut prev = c.at(0.0);
            for i in 1..=1000 {
                let v = c.at(i as f64 / 1000.0);
                let turned = if rising { v < prev - 1e-14 } else { v > prev + 1e-14 };
                prop_assert!(!turned, "turns at {}", i);
                prev = v;
            }
        }
    }

    #[test]
    fn monotone_needs_one_sign_of_the_slope_everywhere() {
        // A straight line, a cubic whose end slopes are of one sign but which turns twice
        // in between, and NaN.
        assert!(monotone(0.0, 1.0, 1.0, 1.0));
        assert!(!monotone(0.0, 0.1, 1.0, 1.0));
        assert!(!monotone(0.0, f64::NAN, 1.0, 1.0));
    }

    #[test]
    fn the_hull_of_non_finite_data_decides_nothing() {
        assert!(hull(0.5, f64::NAN, 0.1, 0.1).is_none());
        assert!(hull(0.5, 0.4, f64::INFINITY, 0.1).is_none());
        assert!(hull(0.5, 0.4, 0.1, f64::NAN).is_none());
        assert_eq!(hull(1.0, 0.0, -1.0, -1.0), Some((0.0, 1.0)));
    }

    #[test]
    fn cubic_extrema() {
        // p(s) = (s - 0.25)(s - 0.75) s = s³ - s² + 0.1875 s; p' roots at (2 ± 1)/... check by value
        let c = Cubic {
            a: 1.0,
            b: -1.0,
            c: 0.1875,
            d: 0.0,
        };
        let e: Vec<f64> = c.extrema().collect();
        assert_eq!(e.len(), 2);
        for s in e {
            let dp = 3.0 * s * s - 2.0 * s + 0.1875;
            assert!(dp.abs() < 1e-14);
        }
        let lin = Cubic {
            a: 0.0,
            b: 1.0,
            c: -1.0,
            d: 0.0,
        };
        assert_eq!(lin.extrema().collect::<Vec<_>>(), vec![0.5]);
    }

    #[test]
    fn solve_finds_the_level_crossing_inside_a_monotone_bracket() {
        // p(s) = s(s - 0.25)(s - 0.75): extrema near 0.1127 and 0.5540.
        let p = Cubic {
            a: 1.0,
            b: -1.0,
            c: 0.1875,
            d: 0.0,
        };
        let e: Vec<f64> = p.extrema().collect();
        let at = |s: f64| (s, p.at(s));
        // Both tolerances land on a simple root to rounding: the last Newton step squares
        // the error.
        for tol in [ROOT_TOL, CROSSING_TOL] {
            assert!((p.solve(at(e[0]), at(e[1]), 0.0, tol) - 0.25).abs() < 1e-15);
            assert!((p.solve(at(e[1]), at(1.0), 0.0, tol) - 0.75).abs() < 1e-15);
        }
        // A level other than 0, on a falling stretch and on a rising one.
        for (lo, hi, level) in [(e[0], e[1], 0.004), (e[1], 1.0, 0.05)] {
            let s = p.solve(at(lo), at(hi), level, CROSSING_TOL);
            assert!(s > lo && s < hi && (p.at(s) - level).abs() < 1e-15, "{s}");
        }
        // A straight line: the chord's crossing is the root.
        let line = Cubic {
            a: 0.0,
            b: 0.0,
            c: -2.0,
            d: 0.75,
        };
        let s = line.solve((0.0, 0.75), (1.0, -1.25), 0.0, CROSSING_TOL);
        assert_eq!(s, 0.375);
        // A triple root (zero slope there): Newton slows, the bracket keeps it converging.
        let q = Cubic {
            a: 1.0,
            b: -1.5,
            c: 0.75,
            d: -0.125,
        };
        assert!(
            (q.solve((0.0, q.at(0.0)), (1.0, q.at(1.0)), 0.0, CROSSING_TOL) - 0.5).abs() < 1e-13
        );
        assert!((q.solve((0.0, q.at(0.0)), (1.0, q.at(1.0)), 0.0, ROOT_TOL) - 0.5).abs() < 1e-7);
    }
}
