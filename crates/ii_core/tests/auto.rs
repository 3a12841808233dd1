//! Method "auto": Dormand–Prince that switches a row to Rodas5P where the row turns stiff and
//! back where the stiffness ends. On a row that never turns stiff it is Dormand–Prince bit
//! for bit; on a stiff one it switches, counts the switch and costs what Rodas5P costs.

use ii_core::batch::{run_batch, BatchInputs, BatchOutput, BatchSpec, MethodSpec};
use ii_core::controller::Singular;
use ii_core::integrate::{Auto, Dopri5, Field, Integrator, NoObserver, Rodas5p};
use ii_core::real::Real;
use ii_core::{ControllerSpec, Status};
use nalgebra::SVector;

use crate::problems::{default_box_row, ode_from_field, stiff_ii_ext, VanDerPol, VDP_REF};

type V2 = SVector<f64, 2>;

/// y(1000) of Van der Pol from y(0) = (2, 0), the reference of the Rodas5P tests.
const VDP_1000: [f64; 2] = VDP_REF[0].1;

#[test]
fn van_der_pol_switches_to_rodas5p_and_agrees_with_radau() {
    let y0 = V2::new(2.0, 0.0);
    let mut last = f64::INFINITY;
    for tol in [1e-6, 1e-8] {
        let out = Auto::new(tol, tol * 1e-2).integrate(
            &VanDerPol,
            0.0,
            y0,
            1000.0,
            1_000_000,
            &mut NoObserver,
        );
        assert_eq!(out.status, Status::Ok, "tol {tol}");
        let e = ((out.y[0] - VDP_1000[0]) / VDP_1000[0]).abs();
        eprintln!(
            "tol {tol}: rel. error {e:e}, {} steps, {} rejected, {} rhs, {} jac, {} switches",
            out.n_steps, out.n_rejected, out.n_rhs, out.n_jac, out.n_switch
        );
        assert!(e < 1e3 * tol && e < last, "tol {tol}: relative error {e:e}");
        last = e;
        assert!(out.n_switch >= 1, "tol {tol}");
        assert!(out.n_jac >= 1 && out.n_lu >= 1, "tol {tol}");
        // Dormand–Prince alone needs of the order of μ·t steps on the slow branches.
        assert!(out.n_steps < 20_000, "tol {tol}: {} steps", out.n_steps);
        let dp = Dopri5::new(tol, tol * 1e-2).integrate(
            &VanDerPol,
            0.0,
            y0,
            1000.0,
            1_000_000,
            &mut NoObserver,
        );
        assert!(
            dp.n_steps > 10 * out.n_steps,
            "{} against {}",
            dp.n_steps,
            out.n_steps
        );
    }
}

/// y' = −λ(t)·(y − sin t) with λ(t) = 10⁴/(1 + t⁸): stiff until t ≈ 2, not after t ≈ 3.
struct Fading;

impl Field<1> for Fading {
    fn time_dependent(&self) -> bool {
        true
    }
    fn field<T: Real<Cond = bool>>(&self, t: T, y: &[T; 1]) -> Result<([T; 1], [T; 3]), Singular> {
        let c = T::splat;
        let t2 = t * t;
        let t4 = t2 * t2;
        let lambda = c(1e4) / (c(1.0) + t4 * t4);
        Ok(([-lambda * (y[0] - t.sin())], [y[0], c(0.0), c(0.0)]))
    }
}

ode_from_field!(Fading, 1);

#[test]
fn a_stiffness_that_ends_switches_there_and_back_and_stays_accurate() {
    let y0 = SVector::from([0.0]);
    let (rtol, atol) = (1e-6, 1e-8);
    let out = Auto::new(rtol, atol).integrate(&Fading, 0.0, y0, 10.0, 1_000_000, &mut NoObserver);
    let reference =
        Rodas5p::new(1e-12, 1e-14).integrate(&Fading, 0.0, y0, 10.0, 1_000_000, &mut NoObserver);
    let dp = Dopri5::new(rtol, atol).integrate(&Fading, 0.0, y0, 10.0, 1_000_000, &mut NoObserver);
    let ro = Rodas5p::new(rtol, atol).integrate(&Fading, 0.0, y0, 10.0, 1_000_000, &mut NoObserver);
    for (name, o) in [("auto", &out), ("dopri5", &dp), ("rodas5p", &ro)] {
        eprintln!(
            "{name}: {} steps, {} rejected, {} rhs, {} jac, {} switches; y {:e}, q {:e}",
            o.n_steps, o.n_rejected, o.n_rhs, o.n_jac, o.n_switch, o.y[0], o.q[0]
        );
    }
    assert_eq!((out.status, reference.status), (Status::Ok, Status::Ok));
    assert_eq!(out.n_switch, 2);
    for (got, want) in [(out.y[0], reference.y[0]), (out.q[0], reference.q[0])] {
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }
    // Rodas5P through the stiff part, Dormand–Prince before and after it: fewer steps than
    // Dormand–Prince alone, fewer Jacobians than Rodas5P alone.
    assert!(
        out.n_steps < dp.n_steps / 2,
        "{} against {}",
        out.n_steps,
        dp.n_steps
    );
    assert!(out.n_jac < ro.n_jac, "{} against {}", out.n_jac, ro.n_jac);
}

#[test]
fn the_step_budget_counts_the_attempts_of_both_methods() {
    let y0 = V2::new(2.0, 0.0);
    let full =
        Auto::new(1e-6, 1e-8).integrate(&VanDerPol, 0.0, y0, 1000.0, 1_000_000, &mut NoObserver);
    let budget = (full.n_steps + full.n_rejected) / 2;
    let out = Auto::new(1e-6, 1e-8).integrate(&VanDerPol, 0.0, y0, 1000.0, budget, &mut NoObserver);
    assert_eq!(out.status, Status::MaxSteps);
    assert_eq!(out.n_steps + out.n_rejected, budget);
    assert!(out.n_switch >= 1 && out.t < 1000.0);
}

fn batch(
    controller: ControllerSpec,
    method: MethodSpec,
    rows: &Rows,
    threads: usize,
) -> BatchOutput {
    let spec = BatchSpec {
        t_eval: vec![0.0, 0.5, 3.0, 11.0, 20.0],
        num_threads: Some(threads),
        ..BatchSpec::new(controller, method)
    };
    let inputs = BatchInputs {
        theta: &rows.theta,
        x0: &rows.x0,
        theta_hat0: &rows.theta_hat0,
        ..Default::default()
    };
    run_batch(&spec, &inputs, None).unwrap()
}

/// Rows of the default box ([`default_box_row`]), with θ̂(0) = (0, 0, θ3) where θ3 is known,
/// else zero.
struct Rows {
    theta: Vec<f64>,
    x0: Vec<f64>,
    theta_hat0: Vec<f64>,
}

fn default_box(n: usize, theta3_known: bool) -> Rows {
    let mut r = Rows {
        theta: vec![],
        x0: vec![],
        theta_hat0: vec![],
    };
    for i in 1..=n {
        let (theta, x0) = default_box_row(i);
        r.theta.extend(theta);
        r.x0.extend(x0);
        r.theta_hat0
            .extend([0.0, 0.0, if theta3_known { theta[2] } else { 0.0 }]);
    }
    r
}

const TOL: (f64, f64) = (1e-6, 1e-9);

fn auto() -> MethodSpec {
    MethodSpec::Auto {
        rtol: TOL.0,
        atol: TOL.1,
        min_step: 0.0,
    }
}

/// Rows `rows` of `a` and `b` agree bit for bit in every output but `n_switch`.
fn assert_same_rows(a: &BatchOutput, b: &BatchOutput, rows: &[usize], ctx: &str) {
    let (dim, n_t) = (a.state_dim, a.u.len() / a.status.len());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for &i in rows {
        let c = format!("{ctx} row {i}");
        assert_eq!(a.status[i], b.status[i], "{c}");
        for (x, y) in [
            (&a.n_steps, &b.n_steps),
            (&a.n_rejected, &b.n_rejected),
            (&a.n_rhs, &b.n_rhs),
            (&a.n_jac, &b.n_jac),
            (&a.n_lu, &b.n_lu),
        ] {
            assert_eq!(x[i], y[i], "{c}");
        }
        for (x, y) in [
            (&a.t_reached, &b.t_reached),
            (&a.settling_time, &b.settling_time),
            (&a.overshoot, &b.overshoot),
            (&a.iae, &b.iae),
            (&a.ise, &b.ise),
            (&a.u_energy, &b.u_energy),
            (&a.u_peak, &b.u_peak),
            (&a.est_error, &b.est_error),
            (&a.load_estimate, &b.load_estimate),
        ] {
            assert_eq!(x[i].to_bits(), y[i].to_bits(), "{c}");
        }
        let (s, u) = (i * dim..(i + 1) * dim, i * n_t..(i + 1) * n_t);
        assert_eq!(
            bits(&a.state_final[s]),
            bits(&b.state_final[i * dim..(i + 1) * dim]),
            "{c}"
        );
        assert_eq!(bits(&a.u[u.clone()]), bits(&b.u[u]), "{c}");
        let st = i * n_t * dim..(i + 1) * n_t * dim;
        assert_eq!(bits(&a.states[st.clone()]), bits(&b.states[st]), "{c}");
    }
}

/// On these 24 rows of the default box with default gains the test never fires under "ii",
/// "ii_paper" and "bs" (on 300 rows of the sweep box it fired on 2 under "bs"); under
/// "ii_ext" it fires on the rows whose step Dormand–Prince holds at its stability limit for
/// tens to hundreds of steps (5 of these 24). Every row that does not switch is Dormand–
/// Prince's bit for bit (Dormand–Prince itself runs on the lanes here, which are the scalar
/// integrator bit for bit).
#[test]
fn default_box_rows_that_do_not_switch_are_dopri5_bit_for_bit() {
    let rows = default_box(24, true);
    let dopri5 = MethodSpec::Dopri5 {
        rtol: TOL.0,
        atol: TOL.1,
        min_step: 0.0,
    };
    for name in ["ii", "ii_paper", "bs", "ii_ext"] {
        let controller = ControllerSpec::by_name(name).unwrap();
        let a = batch(controller, auto(), &rows, 2);
        let d = batch(controller, dopri5, &rows, 1);
        let calm: Vec<usize> = (0..24).filter(|&i| a.n_switch[i] == 0).collect();
        eprintln!("{name}: n_switch {:?}", a.n_switch);
        if name == "ii_ext" {
            assert!(calm.len() >= 12, "{name}: {:?}", a.n_switch);
        } else {
            assert_eq!(calm.len(), 24, "{name}: {:?}", a.n_switch);
        }
        assert_same_rows(&a, &d, &calm, name);
        for i in (0..24).filter(|i| !calm.contains(i)) {
            // A switched row took Jacobians and ends where Dormand–Prince's does, to the
            // tolerances.
            eprintln!(
                "{name} row {i}: auto {} steps {} rejected {} rhs {} jac, dopri5 {} steps {} rhs",
                a.n_steps[i], a.n_rejected[i], a.n_rhs[i], a.n_jac[i], d.n_steps[i], d.n_rhs[i]
            );
            assert!(a.n_jac[i] >= 1 && a.n_lu[i] >= 1, "{name} row {i}");
            assert_eq!(a.status[i], d.status[i], "{name} row {i}");
            let dim = a.state_dim;
            for j in dim * i..dim * (i + 1) {
                let (x, y) = (a.state_final[j], d.state_final[j]);
                assert!(
                    (x - y).abs() <= 1e-4 * y.abs().max(1e-2),
                    "{name} row {i}: {x} {y}"
                );
            }
        }
    }
}

#[test]
fn stiff_ii_ext_rows_switch_and_their_results_do_not_depend_on_the_threads() {
    let rows = default_box(8, false);
    let one = batch(stiff_ii_ext(), auto(), &rows, 1);
    let two = batch(stiff_ii_ext(), auto(), &rows, 2);
    assert_same_rows(&one, &two, &(0..8).collect::<Vec<_>>(), "threads");
    assert_eq!(one.n_switch, two.n_switch);
    eprintln!("n_switch {:?}, n_steps {:?}", one.n_switch, one.n_steps);
    assert!(one.n_switch.iter().any(|&s| s >= 1), "{:?}", one.n_switch);
    assert!(
        one.status.iter().all(|&s| s == Status::Ok.code()),
        "{:?}",
        one.status
    );
    // A row alone gives the bits it gives among the others.
    for i in 0..8 {
        let alone = Rows {
            theta: rows.theta[3 * i..3 * i + 3].to_vec(),
            x0: rows.x0[3 * i..3 * i + 3].to_vec(),
            theta_hat0: rows.theta_hat0[3 * i..3 * i + 3].to_vec(),
        };
        let r = batch(stiff_ii_ext(), auto(), &alone, 1);
        assert_eq!(r.n_switch[0], one.n_switch[i]);
        let dim = one.state_dim;
        assert_eq!(
            r.state_final
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>(),
            one.state_final[dim * i..dim * (i + 1)]
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>(),
            "row {i}"
        );
        assert_eq!(r.n_steps[0], one.n_steps[i], "row {i}");
    }
}
