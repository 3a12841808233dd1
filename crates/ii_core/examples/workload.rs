//! Runs the performance workload once (one thread unless told): `cargo run --release --example workload --
//! [dopri5|rk4|rodas5p|auto] [N] [threads] [widest|avx2|portable] [controller]`. Meant for
//! profilers (perf, callgrind), which need a plain binary; the fourth argument picks the SIMD
//! lanes (default: the widest), the fifth the controller (default "ii").

use ii_core::batch::{run_batch, BatchInputs, BatchSpec, MethodSpec};
use ii_core::ControllerSpec;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (rtol, atol, min_step) = (1e-6, 1e-9, 0.0);
    let method = match args.get(1).map(String::as_str) {
        Some("rk4") => MethodSpec::Rk4 { dt: 1e-3 },
        Some("rodas5p") => MethodSpec::Rodas5p {
            rtol,
            atol,
            min_step,
        },
        Some("auto") => MethodSpec::Auto {
            rtol,
            atol,
            min_step,
        },
        _ => MethodSpec::Dopri5 {
            rtol,
            atol,
            min_step,
        },
    };
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let (mut th, mut x0, mut th0) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let a = (i as f64 * 0.618_033_988_75).fract();
        let b = (i as f64 * 0.414_213_562_37).fract();
        let c = (i as f64 * 0.732_050_807_57).fract();
        th.extend([0.5 * a, 0.5 * b, 0.5 * c]);
        x0.extend([b - 0.5, c - 0.5, 0.0]);
        th0.extend([0.0, 0.0, 0.5 * c]);
    }
    let threads: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    ii_core::set_lane_path(match args.get(4).map(String::as_str) {
        Some("avx2") => ii_core::LanePath::Avx2,
        Some("portable") => ii_core::LanePath::Portable,
        _ => ii_core::LanePath::Widest,
    });
    let spec = BatchSpec {
        num_threads: Some(threads),
        ..BatchSpec::new(
            ControllerSpec::by_name(args.get(5).map_or("ii", String::as_str))
                .expect("a controller name"),
            method,
        )
    };
    let t = std::time::Instant::now();
    let out = run_batch(
        &spec,
        &BatchInputs {
            theta: &th,
            x0: &x0,
            theta_hat0: &th0,
            ..Default::default()
        },
        None,
    )
    .unwrap();
    let el = t.elapsed().as_secs_f64();
    let rhs: i64 = out.n_rhs.iter().sum();
    println!(
        "{n} trajectories in {el:.3} s: {:.0}/s, {:.1} ns per rhs evaluation",
        n as f64 / el,
        el * 1e9 / rhs as f64
    );
}
