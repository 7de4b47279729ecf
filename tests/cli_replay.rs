//! `graphopt replay` on a small simulated world: the figures in the stats JSON, the final
//! estimate written, and errors on inputs it cannot replay.

#[path = "support/cli.rs"]
mod support_cli;
use std::path::PathBuf;
use support_cli::graphopt;

fn temp_dir(test: &str) -> PathBuf {
    support_cli::temp_dir("replay", test)
}

/// `graphopt simulate 2d` with this many poses, into `dir`.
fn simulated_world(dir: &std::path::Path, poses: usize) -> PathBuf {
    let world = dir.join("w.g2o");
    let sim = graphopt(&[
        "simulate",
        "2d",
        "--poses",
        &poses.to_string(),
        "-o",
        world.to_str().unwrap(),
    ]);
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    world
}

/// `graphopt replay WORLD --stats STATS` and `extra`, which must succeed.
fn replay(
    world: &std::path::Path,
    stats: &std::path::Path,
    extra: &[&str],
) -> std::process::Output {
    let mut args = vec![
        "replay",
        world.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let r = graphopt(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    r
}

#[test]
fn replays_a_simulated_world_and_reports_its_figures() {
    let dir = temp_dir("world");
    let (stats, out) = (dir.join("s.json"), dir.join("o.g2o"));
    let world = simulated_world(&dir, 300);
    let r = replay(&world, &stats, &["-o", out.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        stdout.contains("300 updates") && stdout.contains("p99"),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("replay: 300/300"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(json["updates"], 300);
    let (median, p90, p99, max) = (
        json["latency_median"].as_f64().unwrap(),
        json["latency_p90"].as_f64().unwrap(),
        json["latency_p99"].as_f64().unwrap(),
        json["latency_max"].as_f64().unwrap(),
    );
    assert!(
        0.0 < median && median <= p90 && p90 <= p99 && p99 <= max,
        "{json}"
    );
    assert!(json["seconds_total"].as_f64().unwrap() >= max);
    // The final chi2 is the written estimate's, and batch optimization from it gains little.
    let replay_chi2 = json["final_chi2"].as_f64().unwrap();
    let opt_stats = dir.join("opt.json");
    let o = graphopt(&[
        "optimize",
        out.to_str().unwrap(),
        "--guess",
        "none",
        "--stats",
        opt_stats.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let opt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&opt_stats).unwrap()).unwrap();
    let (initial, optimum) = (
        opt["initial_chi2"].as_f64().unwrap(),
        opt["final_chi2"].as_f64().unwrap(),
    );
    assert!(
        (initial - replay_chi2).abs() < 1e-6 * replay_chi2,
        "{initial} {replay_chi2}"
    );
    assert!(
        (replay_chi2 - optimum) / optimum < 1e-3,
        "{replay_chi2} {optimum}"
    );
}

#[test]
fn a_bal_problem_cannot_be_replayed() {
    let dir = temp_dir("bal");
    let bal = dir.join("p.txt");
    // One camera, one point, one observation.
    std::fs::write(
        &bal,
        "1 1 1\n0 0 1.0 2.0\n0\n0\n0\n0\n0\n0\n500\n0\n0\n0\n0\n1\n",
    )
    .unwrap();
    let r = graphopt(&["replay", bal.to_str().unwrap()]);
    assert_eq!(
        r.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("replay is for graphs"));
}

/// `--trace` writes one line per update whose counts add up to the stats' totals.
#[test]
fn the_trace_has_one_line_per_update_adding_up_to_the_stats() {
    let dir = temp_dir("trace");
    let (stats, trace) = (dir.join("s.json"), dir.join("t.csv"));
    let world = simulated_world(&dir, 200);
    replay(&world, &stats, &["--trace", trace.to_str().unwrap(), "-q"]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|&h| h == name).expect(name);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 200);
    assert!(rows.iter().all(|r| r.len() == header.len()));
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[col("update")], (k + 1) as f64);
        assert!(r[col("in_place")] == 0.0 || r[col("in_place")] == 1.0);
    }
    let sum = |name: &str| rows.iter().map(|r| r[col(name)]).sum::<f64>();
    assert_eq!(sum("affected"), json["affected_columns"].as_f64().unwrap());
    assert_eq!(sum("relinearized"), json["relinearized"].as_f64().unwrap());
    assert_eq!(sum("in_place"), json["in_place_updates"].as_f64().unwrap());
    assert!(sum("in_place") > 0.0 && sum("relinearized") > 0.0, "{json}");
    // Each update's own time is inside the replay's measurement of it (to the trace's six
    // digits).
    let slowest = rows
        .iter()
        .map(|r| r[col("seconds")])
        .fold(0.0f64, f64::max);
    assert!(slowest > 0.0 && slowest <= json["latency_max"].as_f64().unwrap() * (1.0 + 1e-5));
}
