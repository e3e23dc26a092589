//! Criterion benchmarks of the CPG core: one RK4 step of the four-oscillator network (10)–(13),
//! and whole designs (exact method: a trot, one evaluation; a walk, the gain search; the paper's
//! reduced design).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use quadcpg::Gait;
use quadcpg::cpg::{design, DesignSpec, Method, Network};

fn bench_step(c: &mut Criterion) {
    let d = design(&DesignSpec::for_gait(Gait::Walk)).expect("walk design");
    let mut net = Network::new(&d);
    net.randomize(1);
    c.bench_function("network_rk4_step", |b| {
        b.iter(|| {
            net.step(black_box(1e-3));
        })
    });
    black_box(net.phase_diffs());
    c.bench_function("network_step_and_phase_diffs", |b| {
        b.iter(|| {
            net.step(black_box(1e-3));
            black_box(net.phase_diffs())
        })
    });
}

fn bench_design(c: &mut Criterion) {
    for (name, gait, method) in [
        ("design_trot_exact", Gait::Trot, Method::Exact),
        ("design_walk_exact", Gait::Walk, Method::Exact),
        ("design_gallop_transverse_exact", Gait::GallopTransverse, Method::Exact),
        ("design_paper_paper", Gait::Paper, Method::Paper),
    ] {
        let mut spec = DesignSpec::for_gait(gait);
        spec.method = method;
        c.bench_function(name, |b| b.iter(|| design(black_box(&spec)).expect("design")));
    }
}

criterion_group!(benches, bench_step, bench_design);
criterion_main!(benches);
