use prt_core::sh::ShRotation;
use std::time::Instant;
#[test]
fn perf() {
    let r = glam::DMat3::from_axis_angle(glam::DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
    for bands in [3usize, 9, 17, 33, 101] {
        let reps = if bands == 101 { 20 } else { 200 };
        let t = Instant::now();
        for _ in 0..reps { std::hint::black_box(ShRotation::from_mat3(bands, &r).unwrap()); }
        let dt = t.elapsed() / reps as u32;
        let rot = ShRotation::from_mat3(bands, &r).unwrap();
        let f = vec![1.0; bands*bands]; let mut o = vec![0.0; bands*bands];
        let t = Instant::now();
        for _ in 0..reps { rot.apply(&f, &mut o).unwrap(); std::hint::black_box(&o); }
        eprintln!("bands {bands}: build {dt:?}, apply {:?}", t.elapsed() / reps as u32);
    }
}
