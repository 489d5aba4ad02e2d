//! The inner loop of dataset generation: FK and collision points of one arm
//! configuration, and the 36 inter-arm point distances of one pair.

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::IsometryMatrix3;
use tandem::kinematics::{chain::transform_xyz_rpy, Arm, Robot, Setup};
use tandem::sca::ArmGrid;

fn iiwa7() -> Arc<Robot> {
    Arc::new(
        Robot::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("kinematics/iiwa7.toml"))
            .unwrap(),
    )
}

fn bench(c: &mut Criterion) {
    let r = iiwa7();
    let arm = Arm::new("a", r.clone(), IsometryMatrix3::identity());
    let other = Arm::new("b", r, transform_xyz_rpy([0.0, -1.3, 0.144383], [0.0; 3]));
    let q = [0.3, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1];
    let mut s = arm.new_state();
    c.bench_function("fk_points_one_arm", |b| {
        b.iter(|| {
            arm.forward(black_box(&q), &mut s);
            black_box(&s.points);
        })
    });
    let trig: Vec<(f64, f64)> = q.iter().map(|v| v.sin_cos()).collect();
    c.bench_function("fk_points_one_arm_tabulated_trig", |b| {
        b.iter(|| {
            arm.robot
                .chain()
                .forward_trig(&arm.base, black_box(&q), &trig, &mut s.chain);
            arm.update_points(&mut s);
            black_box(&s.points);
        })
    });
    // Amortised over the default setup's 20 deg grid (328,536 configurations), as the
    // dataset stage enumerates it.
    let setup = Setup::embedded_default().unwrap();
    let grid = ArmGrid::new(&setup.arms[0], None).unwrap();
    let n = grid.grid.len();
    let mut g = c.benchmark_group("grid");
    g.throughput(criterion::Throughput::Elements(n));
    g.sample_size(10);
    g.bench_function("fk_points_grid_walk_20deg", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            grid.walk(0..n, |_, _, st| acc += st.points[5].z);
            black_box(acc)
        })
    });
    g.finish();
    let mut jac = arm.new_jacobians();
    arm.forward(&q, &mut s);
    c.bench_function("point_jacobians_one_arm", |b| {
        b.iter(|| {
            arm.point_jacobians(black_box(&s), &mut jac);
            black_box(&jac);
        })
    });
    let grad = [0.1; 18];
    let mut out = [0.0; 7];
    c.bench_function("pull_back_one_arm", |b| {
        b.iter(|| {
            arm.pull_back(&mut s, black_box(&grad), &mut out);
            black_box(&out);
        })
    });
    let mut t = other.new_state();
    other.forward(&[-0.2, 0.4, 0.1, -0.9, 0.3, -0.5, 0.0], &mut t);
    // Points as f32 triples, the layout the dataset stage works on.
    let pi: Vec<[f32; 3]> = s
        .points
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let pj: Vec<[f32; 3]> = t
        .points
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    c.bench_function("pair_36_distances_min", |b| {
        b.iter(|| {
            let mut best = f32::INFINITY;
            for a in black_box(&pi) {
                for q in black_box(&pj) {
                    let d = (a[0] - q[0]).powi(2) + (a[1] - q[1]).powi(2) + (a[2] - q[2]).powi(2);
                    best = best.min(d);
                }
            }
            black_box(best.sqrt())
        })
    });
}

criterion_group!(benches, bench);

fn bench_trig(c: &mut Criterion) {
    let q = [0.3f64, -0.5, 0.2, 1.0, -0.4, 0.6, 0.1];
    c.bench_function("sin_cos_x7", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for v in black_box(&q) {
                let (s, c) = v.sin_cos();
                acc += s + c;
            }
            black_box(acc)
        })
    });
}
criterion_group!(trig, bench_trig);
criterion_main!(benches, trig);
