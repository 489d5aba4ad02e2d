//! SCA labelling: the per-pair kernel (36 centre distances and the label rule).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use tandem::kinematics::{LabelRule, Setup};
use tandem::sca::{ArmConfigs, ArmGrid, PairLabeler};

fn bench(c: &mut Criterion) {
    let setup = Setup::embedded_default().unwrap();
    let step = Some(60f64.to_radians());
    let a = ArmConfigs::from_grid(&ArmGrid::new(&setup.arms[0], step).unwrap(), false);
    let b = ArmConfigs::from_grid(&ArmGrid::new(&setup.arms[1], step).unwrap(), false);
    let n = 64.min(a.len()).min(b.len());
    let mut g = c.benchmark_group("label");
    g.throughput(criterion::Throughput::Elements((n * n) as u64));
    for (name, rule) in [
        ("paper", LabelRule::Paper),
        ("reference", LabelRule::Reference),
    ] {
        let mut spec = setup.labels;
        spec.rule = rule;
        let l = PairLabeler::new(&spec, &setup.arms[0].arm.robot, &setup.arms[1].arm.robot);
        g.bench_function(format!("{name}_{n}x{n}_pairs"), |bch| {
            bch.iter(|| {
                let mut kept = 0u32;
                for i in 0..n {
                    for j in 0..n {
                        kept += l.label(black_box(a.soa_of(i)), b.soa_of(j)).is_some() as u32;
                    }
                }
                black_box(kept)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
