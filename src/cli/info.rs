//! `graphopt info`: prints the problem API's description of a file.

use std::path::PathBuf;

use graphopt_problem::{Gauge, ReadOptions};

use super::Failure;

#[derive(clap::Args)]
pub struct Args {
    /// Graph file (g2o, TORO or BAL, detected by content; plain or gzip-compressed).
    input: PathBuf,
}

fn short(name: &str) -> &str {
    name.rsplit("::").next().unwrap_or(name)
}

fn count_of(counts: &[(&str, usize)], suffix: &str) -> usize {
    counts
        .iter()
        .filter(|(t, _)| short(t) == suffix)
        .map(|(_, n)| n)
        .sum()
}

pub fn run(args: Args) -> Result<(), Failure> {
    let p = super::progress::read_problem(&args.input, &ReadOptions::default())?;
    let d = p.describe();
    if let graphopt_problem::Model::Bal(bal) = p.model() {
        println!("{} (BAL)", args.input.display());
        println!("  cameras: {}", bal.cameras.len());
        println!(
            "  points: {} (eliminated by the Schur complement when optimizing)",
            bal.points.len()
        );
        println!("  observations: {}", bal.num_observations());
        println!("  connected components: {}", d.components);
        println!(
            "  gauge: free (7 directions: rotation, translation, scale), left to LM's damping"
        );
        println!(
            "  initial chi2: {:.6} ({} observations behind their camera)",
            d.chi2,
            d.behind.unwrap_or(0)
        );
        return Ok(());
    }
    let vertices: usize = d.vertex_counts.iter().map(|(_, n)| n).sum();
    let edges: usize = d.edge_counts.iter().map(|(_, n)| n).sum();
    match d.format {
        graphopt_problem::Format::G2o => println!("{}", args.input.display()),
        f => println!("{} ({})", args.input.display(), f.as_str().to_uppercase()),
    }
    println!("  vertices: {vertices}");
    for (t, n) in &d.vertex_counts {
        println!("    {:<24} {n}", short(t));
    }
    println!("  edges: {edges}");
    for (t, n) in &d.edge_counts {
        println!("    {:<24} {n}", short(t));
    }
    for (tag, n) in &d.skipped {
        println!("  skipped (unknown tag): {tag} x{n}");
    }
    println!("  connected components: {}", d.components);
    println!(
        "  fixed vertices: {} {:?}",
        d.fixed.len(),
        &d.fixed[..d.fixed.len().min(10)]
    );
    let gauge = match (d.anchored, d.default_gauge) {
        (true, _) => "fixed",
        (false, Gauge::FixOne) => {
            "free: no fixed vertex and no prior (optimize fixes the smallest id)"
        }
        (false, _) => "free: no fixed vertex and no prior",
    };
    println!("  gauge: {gauge}");
    if d.default_solver == graphopt_problem::SolverKind::Schur {
        let points = count_of(&d.vertex_counts, "VertexPointXYZ")
            + count_of(&d.vertex_counts, "VertexPointXY");
        println!("  solver: schur ({points} points eliminated when optimizing)");
    }
    println!("  initial chi2: {:.6}", d.chi2);
    Ok(())
}
