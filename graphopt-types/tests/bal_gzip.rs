//! BAL problems distributed gzip-compressed read the same as plain ones; a bad gzip stream is a
//! clear error.

use std::io::Write;

use graphopt_types::io::bal::BalProblem;
use graphopt_types::sim::ba::{simulate, BaConfig};

#[test]
fn gzip_bal_reads_like_plain() {
    let world = simulate(
        &BaConfig {
            num_cameras: 4,
            num_points: 40,
            ..Default::default()
        },
        3,
    );
    let text = world.problem.to_text().expect("writable");
    let dir = std::env::temp_dir().join(format!("graphopt-balgz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plain = dir.join("p.txt");
    let gz = dir.join("p.txt.gz");
    std::fs::write(&plain, &text).unwrap();
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(text.as_bytes()).unwrap();
    std::fs::write(&gz, enc.finish().unwrap()).unwrap();
    let a = BalProblem::read(&plain).unwrap();
    let b = BalProblem::read(&gz).unwrap();
    assert_eq!(a.to_text(), b.to_text());
    assert_eq!(a.chi2(), b.chi2());
    // A truncated gzip stream is an I/O error naming the file, not a panic.
    let bytes = std::fs::read(&gz).unwrap();
    let cut = dir.join("cut.txt.gz");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = BalProblem::read(&cut)
        .err()
        .expect("truncated gzip must fail")
        .to_string();
    assert!(err.contains("cut.txt.gz"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
