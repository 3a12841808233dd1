//! The closed loop's exact Jacobian (duals, nested inside the laws that differentiate
//! themselves) against central differences, for every controller, with and without the
//! plant's conditions; and its values against the right-hand side, bit for bit.

use ii_core::closed_loop::ClosedLoop;
use ii_core::conditions::Conditions;
use ii_core::controller::{BsGains, Controller, IiExtGains, IiGains};
use ii_core::integrate::{linearize, Linearization, OdeSystem};
use ii_core::{with_controller, ControllerSpec, PlantParams, State, Vec3};

use crate::problems::stiff_ii_ext;

struct Rng(u64);

impl Rng {
    /// Uniform on [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Every controller, with gains away from the defaults where a default would hide a term.
fn controllers() -> Vec<ControllerSpec> {
    vec![
        ControllerSpec::Ii(IiGains::default()),
        ControllerSpec::IiPaper(IiGains {
            delta: 2.0,
            k1: 0.5,
            k2: 1.5,
            k_load: 0.0,
        }),
        ControllerSpec::Ii(IiGains {
            k_load: 1.5,
            ..IiGains::default()
        }),
        ControllerSpec::Bs(BsGains {
            c: [1.0, 2.0, 1.5],
            gamma: [1.0, 0.5, 2.0],
            theta3_min: 0.05,
            gamma_load: 0.0,
        }),
        ControllerSpec::Bs(BsGains {
            gamma_load: 2.0,
            ..BsGains::default()
        }),
        ControllerSpec::IiExt(IiExtGains::default()),
        ControllerSpec::IiExt(IiExtGains {
            anti_windup: false,
            ..IiExtGains::default()
        }),
        ControllerSpec::IiExt(IiExtGains {
            k_load: 1.0,
            ..IiExtGains::default()
        }),
        stiff_ii_ext(),
    ]
}

/// The kinds of conditions: none; a voltage limit; another true plant; a load torque; all.
fn conditions(kind: usize, k: &ii_core::plant::Constants, u_max: f64) -> Conditions {
    let mut c = Conditions::ideal(k);
    if kind == 1 || kind == 4 {
        c.u_max = u_max;
        c.limited = true;
    }
    if kind == 2 || kind == 4 {
        let p = PlantParams {
            d: 1.2,
            m: 0.04,
            b: 0.8,
            km: 11.0,
            h: 0.6,
            n: 9.0,
        };
        c.plant = p.constants().unwrap();
    }
    if kind == 3 || kind == 4 {
        c.load = [0.3, -0.7, 2.5];
        c.loaded = true;
    }
    c
}

/// `∂f/∂y`, `∂f/∂t`, `∂g/∂y`, `∂g/∂t`.
type Partials<const N: usize> = ([[f64; N]; N], [f64; N], [[f64; N]; 3], [f64; 3]);

/// Central differences of `f` and `g` in each state component and in `t`, with steps `rel`
/// times the component's magnitude (at least 1).
fn central<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t: f64,
    y: &State<N>,
    rel: f64,
) -> Option<Partials<N>> {
    let (mut fy, mut ft, mut gy, mut gt) = ([[0.0; N]; N], [0.0; N], [[0.0; N]; 3], [0.0; 3]);
    for j in 0..=N {
        let scale = if j < N { y[j].abs().max(1.0) } else { 1.0 };
        let h = rel * scale;
        let (mut yp, mut ym) = (*y, *y);
        let (mut tp, mut tm) = (t, t);
        if j < N {
            yp[j] += h;
            ym[j] -= h;
        } else {
            tp += h;
            tm -= h;
        }
        let (fp, gp) = sys.rhs_quad(tp, &yp).ok()?;
        let (fm, gm) = sys.rhs_quad(tm, &ym).ok()?;
        // The step actually taken (rounded), as the denominator.
        let width = if j < N { yp[j] - ym[j] } else { tp - tm };
        let (df, dg) = ((fp - fm) / width, (gp - gm) / width);
        for i in 0..N {
            if j < N {
                fy[i][j] = df[i];
            } else {
                ft[i] = df[i];
            }
        }
        for i in 0..3 {
            if j < N {
                gy[i][j] = dg[i];
            } else {
                gt[i] = dg[i];
            }
        }
    }
    Some((fy, ft, gy, gt))
}

/// Central differences at steps 4e-6 and 2e-6 (relative), Richardson-extrapolated:
/// `(4·D(h/2) − D(h))/3` cancels the h² term, leaving O(h⁴). The laws of "ii_ext" are
/// polynomials of high degree whose third derivatives can be 10⁶ times their first, where a
/// plain central difference errs by 1e-5.
fn differences<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t: f64,
    y: &State<N>,
) -> Option<Partials<N>> {
    let (a, b) = (central(sys, t, y, 4e-6)?, central(sys, t, y, 2e-6)?);
    let r = |x: f64, y: f64| (4.0 * y - x) / 3.0;
    Some((
        std::array::from_fn(|i| std::array::from_fn(|j| r(a.0[i][j], b.0[i][j]))),
        std::array::from_fn(|i| r(a.1[i], b.1[i])),
        std::array::from_fn(|i| std::array::from_fn(|j| r(a.2[i][j], b.2[i][j]))),
        std::array::from_fn(|i| r(a.3[i], b.3[i])),
    ))
}

/// The largest difference between the exact partials and the differenced ones, each scaled by
/// 1 + the largest partial of its row + the magnitude of the value differenced: the
/// extrapolated differences err by O(h⁴) (truncation) plus about ε·|f|/h (rounding, 1e-10 of
/// that scale at h = 2e-6).
fn worst<const N: usize>(lin: &Linearization<N>, d: &Partials<N>) -> f64 {
    let mut w = 0.0f64;
    for i in 0..N {
        let row = lin.fy[i]
            .iter()
            .fold(lin.ft[i].abs(), |m, v| m.max(v.abs()));
        let scale = 1.0 + row + lin.f[i].abs();
        for j in 0..N {
            w = w.max((lin.fy[i][j] - d.0[i][j]).abs() / scale);
        }
        w = w.max((lin.ft[i] - d.1[i]).abs() / scale);
    }
    for i in 0..3 {
        let row = lin.gy[i]
            .iter()
            .fold(lin.gt[i].abs(), |m, v| m.max(v.abs()));
        let scale = 1.0 + row + lin.g[i].abs();
        for j in 0..N {
            w = w.max((lin.gy[i][j] - d.2[i][j]).abs() / scale);
        }
        w = w.max((lin.gt[i] - d.3[i]).abs() / scale);
    }
    w
}

fn check<const N: usize, C: Controller<N>>(ctrl: C, name: &str) -> usize {
    let k = PlantParams::default().constants().unwrap();
    let mut rng = Rng(0x5eed ^ N as u64);
    let mut checked = 0;
    for trial in 0..400 {
        let kind = trial % 5;
        let theta = Vec3::new(
            rng.uniform(0.0, 0.3),
            rng.uniform(0.0, 0.3),
            rng.uniform(0.0, 0.3),
        );
        let mut y = State::<N>::zeros();
        for i in 0..N {
            y[i] = rng.uniform(-1.0, 1.0);
        }
        y[5] = rng.uniform(0.0, 0.5);
        let t = rng.uniform(0.0, 5.0);
        // Half of the limited rows saturate: a limit below the unlimited input's magnitude.
        let free = ClosedLoop::with_conditions(k, theta, ctrl, conditions(0, &k, 1.0));
        let Ok(e) = free.eval(t, &y) else { continue };
        let u_max = e.u.abs() * if trial % 2 == 0 { 0.5 } else { 2.0 };
        let sys = ClosedLoop::with_conditions(k, theta, ctrl, conditions(kind, &k, u_max));
        let Ok(lin) = linearize(&sys, t, &y) else {
            continue;
        };
        // The values are the right-hand side's, bit for bit.
        let (f, g) = sys.rhs_quad(t, &y).unwrap();
        for i in 0..N {
            assert_eq!(lin.f[i].to_bits(), f[i].to_bits(), "{name}: f[{i}]");
        }
        for i in 0..3 {
            assert_eq!(lin.g[i].to_bits(), g[i].to_bits(), "{name}: g[{i}]");
        }
        let Some(d) = differences(&sys, t, &y) else {
            continue;
        };
        let w = worst(&lin, &d);
        assert!(
            w < 1e-6,
            "{name}, conditions {kind}, trial {trial}: Jacobian off by {w:e} (scaled)\n\
             exact {:?}\ndifferenced {:?}",
            lin.fy,
            d.0
        );
        if kind != 3 && kind != 4 {
            assert!(lin.ft.iter().chain(&lin.gt).all(|&v| v == 0.0));
        } else {
            assert!(lin.ft[1] != 0.0, "{name}: the load's ∂f/∂t is missing");
        }
        if kind == 1 && trial % 2 == 0 {
            // Saturated: the input, hence x3', no longer depends on the law's arguments
            // through u, only through the plant's own terms.
            assert_eq!(lin.gy[2].iter().filter(|&&v| v != 0.0).count(), 0, "{name}");
        }
        checked += 1;
    }
    checked
}

#[test]
fn the_jacobian_agrees_with_central_differences_for_every_controller_and_condition() {
    for spec in controllers() {
        let name = spec.info().name;
        let n = with_controller!(spec, |c| check(c, name));
        assert!(n > 300, "{name}: only {n} states checked");
    }
}
