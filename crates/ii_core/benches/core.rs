//! Criterion benchmarks of the core: the closed-loop right-hand side of each controller (the
//! cost the paper calls backstepping's "computing expansion"), one trajectory per method, and a
//! batch of 10^4 trajectories of the performance workload.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec};
use ii_core::closed_loop::ClosedLoop;
use ii_core::controller::{Controller, CONTROLLERS};
use ii_core::integrate::OdeSystem;
use ii_core::{with_controller, ControllerSpec, PlantParams, Vec3};

const DOPRI5: MethodSpec = MethodSpec::Dopri5 {
    rtol: 1e-6,
    atol: 1e-9,
    min_step: 0.0,
};
const RK4: MethodSpec = MethodSpec::Rk4 { dt: 1e-3 };

fn rhs(c: &mut Criterion) {
    let k = PlantParams::default().constants().unwrap();
    let mut g = c.benchmark_group("rhs");
    for info in CONTROLLERS {
        let (name, spec) = (info.name, ControllerSpec::by_name(info.name).unwrap());
        with_controller!(spec, |ctrl| {
            // The controller's own states, if any, as it starts them.
            let y = ctrl.initial_state(&k, &[0.3, -0.2, 0.1], &[0.05, 0.1, 0.3], f64::INFINITY);
            let sys = ClosedLoop::new(k, Vec3::new(0.1, 0.2, 0.3), ctrl);
            g.bench_function(name, |b| {
                b.iter(|| sys.rhs_quad(0.0, black_box(&y)).unwrap())
            });
        });
    }
    g.finish();
}

/// The performance workload's inputs: θ ~ U[0, 0.5]³, x0 = (U[−0.5, 0.5]², 0), θ̂(0) = (0, 0, θ3),
/// from a fixed-seed generator (SplitMix64) so the bench needs no RNG crate.
fn workload(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut state = 12345u64;
    let mut uniform = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut th, mut x0, mut th0) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        let u: Vec<f64> = (0..5).map(|_| uniform()).collect();
        th.extend([0.5 * u[0], 0.5 * u[1], 0.5 * u[2]]);
        x0.extend([u[3] - 0.5, u[4] - 0.5, 0.0]);
        th0.extend([0.0, 0.0, 0.5 * u[2]]);
    }
    (th, x0, th0)
}

fn spec(method: MethodSpec) -> BatchSpec {
    BatchSpec::new(ControllerSpec::by_name("ii").unwrap(), method)
}

fn trajectory(c: &mut Criterion) {
    let (th, x0, th0) = workload(1);
    let inputs = BatchInputs {
        theta: &th,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let mut g = c.benchmark_group("trajectory");
    for (name, m) in [("dopri5", DOPRI5), ("rk4", RK4)] {
        let s = spec(m);
        g.bench_function(name, |b| b.iter(|| run_batch(&s, &inputs, None).unwrap()));
    }
    g.finish();
}

fn batch(c: &mut Criterion) {
    let n = 10_000;
    let (th, x0, th0) = workload(n);
    let inputs = BatchInputs {
        theta: &th,
        x0: &x0,
        theta_hat0: &th0,
        ..Default::default()
    };
    let mut g = c.benchmark_group("batch_10k");
    g.sample_size(10);
    for (name, m) in [("dopri5", DOPRI5), ("rk4", RK4)] {
        let s = spec(m);
        g.bench_function(name, |b| {
            b.iter_batched(
                || (),
                |_| run_batch(&s, &inputs, None).unwrap(),
                BatchSize::PerIteration,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, rhs, trajectory, batch);
criterion_main!(benches);
