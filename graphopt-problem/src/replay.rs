//! Replaying a recorded graph through the incremental optimizer, one vertex at a time, as an
//! online SLAM system would have built it (`graphopt replay`).
//!
//! The protocol is the one of `../shared/bench/py/run_gtsam_isam2.py` (GTSAM's iSAM2), so
//! the two are compared on the same work: vertices are added in increasing file id; a pose
//! `k` starts at the current estimate of the vertex added before it composed with the odometry
//! edge `(k−1, k)` when there is one (else at that estimate), other vertices (landmarks) at the
//! file's estimate; every edge enters with its last vertex; one update per vertex, timed
//! (what a front end waits for). The gauge: as batch optimization, the pose with the smallest
//! id is fixed when nothing anchors the file (GTSAM's script puts a tight prior on it).

use std::time::Instant;

use graphopt_core::incremental::{Incremental, IncrementalOptions, UpdateStats};
use graphopt_core::{AnyVertexId, Gauge, Graph};
use graphopt_types::{EdgeSE2, EdgeSE3, VertexSE2, VertexSE3};

use crate::{Model, Problem, ProblemError};

/// What a replay measured.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayReport {
    /// Updates run (one per vertex).
    pub updates: usize,
    /// Wall time of the whole replay (placing, updating), in seconds.
    pub seconds_total: f64,
    /// Wall time of each update, in seconds, in order.
    pub latencies: Vec<f64>,
    /// chi2 of the whole graph at the final estimate, `Σ eᵀ Ω e` (g2o's convention, as batch
    /// optimization reports it).
    pub final_chi2: f64,
    /// The vertex (file id) fixed for the gauge, if any.
    pub gauge_fixed: Option<i64>,
    /// Block columns refactored over the replay (the affected sets).
    pub affected: usize,
    /// Relinearizations over the replay.
    pub relinearized: usize,
    /// Updates that reordered and refactored everything.
    pub full_refactors: usize,
    /// Scalar entries of the factor at the end.
    pub factor_entries: usize,
    /// Entries of the frontal matrices over the replay (the dense work).
    pub front_entries: usize,
    /// Updates that updated the factor in place by the new edges' rows (no refactorization).
    pub in_place: usize,
}

impl ReplayReport {
    /// The `p`-th percentile of the latencies (`0 ≤ p ≤ 100`), linearly interpolated between
    /// order statistics as numpy's default, so that it compares with the Python runner's.
    pub fn latency_percentile(&self, p: f64) -> f64 {
        let mut v = self.latencies.clone();
        if v.is_empty() {
            return 0.0;
        }
        v.sort_by(f64::total_cmp);
        let x = p.clamp(0.0, 100.0) / 100.0 * (v.len() - 1) as f64;
        let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
        v[lo] + (v[hi] - v[lo]) * (x - lo as f64)
    }
}

impl Problem {
    /// Replays the graph through the incremental optimizer (see the [module docs](self));
    /// `progress(done, total, stats)` sees every update. The problem holds the final estimate
    /// afterwards (to write it).
    pub fn replay(
        &mut self,
        options: &IncrementalOptions,
        mut progress: impl FnMut(usize, usize, &UpdateStats),
    ) -> Result<ReplayReport, ProblemError> {
        if matches!(self.model, Model::Bal(_)) {
            return Err(ProblemError::Unsupported(format!(
                "{}: replay is for graphs with vertex ids (g2o, TORO), not BAL problems",
                self.name
            )));
        }
        let gauge_fixed = self.apply_gauge(Gauge::FixOne);
        let Model::Graph(g) = &mut self.model else {
            unreachable!("checked above")
        };
        let n = g.graph.num_vertices();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&v| g.file_ids[v]);
        // Odometry: the edge (k−1, k) into each vertex k, by file ids.
        let mut odo2 = vec![None; n];
        for e in g.graph.edges_of::<EdgeSE2, 3, 6>() {
            let (a, b) = (e.ids.0.index(), e.ids.1.index());
            if g.file_ids[b] == g.file_ids[a] + 1 {
                odo2[b] = Some(e.measurement);
            }
        }
        let mut odo3 = vec![None; n];
        for e in g.graph.edges_of::<EdgeSE3, 6, 12>() {
            let (a, b) = (e.ids.0.index(), e.ids.1.index());
            if g.file_ids[b] == g.file_ids[a] + 1 {
                odo3[b] = Some(e.measurement);
            }
        }
        let file_ids = g.file_ids.clone();
        let mut inc = Incremental::holding_back(std::mem::take(&mut g.graph), options.clone());
        let mut report = ReplayReport {
            updates: 0,
            seconds_total: 0.0,
            latencies: Vec::with_capacity(n),
            final_chi2: 0.0,
            gauge_fixed,
            affected: 0,
            relinearized: 0,
            full_refactors: 0,
            factor_entries: 0,
            front_entries: 0,
            in_place: 0,
        };
        let t0 = Instant::now();
        let mut failure = None;
        for (k, &v) in order.iter().enumerate() {
            if k > 0 {
                let prev = order[k - 1];
                let consecutive = file_ids[prev] + 1 == file_ids[v];
                let (z2, z3) = if consecutive {
                    (odo2[v], odo3[v])
                } else {
                    (None, None)
                };
                place(&mut inc, prev, v, z2, z3);
            }
            let t = Instant::now();
            inc.reveal(any(inc.graph(), v));
            let stats = match inc.update() {
                Ok(s) => s,
                Err(source) => {
                    failure = Some(source);
                    break;
                }
            };
            report.latencies.push(t.elapsed().as_secs_f64());
            report.updates += 1;
            report.affected += stats.affected;
            report.relinearized += stats.relinearized;
            report.full_refactors += stats.full as usize;
            report.front_entries += stats.front_entries;
            report.in_place += stats.in_place as usize;
            progress(k + 1, n, &stats);
        }
        report.seconds_total = t0.elapsed().as_secs_f64();
        report.factor_entries = inc.factor_entries();
        report.final_chi2 = inc.graph().plain_chi2();
        let Model::Graph(g) = &mut self.model else {
            unreachable!("checked above")
        };
        g.graph = inc.into_graph();
        match failure {
            Some(source) => Err(ProblemError::Optimize {
                name: self.name.clone(),
                source,
            }),
            None => Ok(report),
        }
    }
}

fn any(graph: &Graph, v: usize) -> AnyVertexId {
    graph.any_vertex(v).expect("vertex index in range")
}

/// Places held-back vertex `v` from the current estimate of `prev` (the vertex added before
/// it): composed with the odometry measurement when there is one, else at that estimate, for
/// poses of the same type; other vertices keep the file's estimate.
fn place(
    inc: &mut Incremental,
    prev: usize,
    v: usize,
    odo2: Option<graphopt_types::SE2>,
    odo3: Option<graphopt_types::SE3>,
) {
    let g = inc.graph();
    let (pv, vv) = (any(g, prev), any(g, v));
    if g.is_fixed(vv) {
        return;
    }
    if let (Some(p), Some(t)) = (g.typed::<VertexSE2>(pv), g.typed::<VertexSE2>(vv)) {
        let cur = g.vertex(p).0;
        let est = VertexSE2(odo2.map_or(cur, |z| cur.compose(&z)));
        // A vertex not yet revealed is never in the system.
        let _ = inc.set_estimate(t, est);
    } else if let (Some(p), Some(t)) = (g.typed::<VertexSE3>(pv), g.typed::<VertexSE3>(vv)) {
        let cur = g.vertex(p).0;
        let est = VertexSE3(odo3.map_or(cur, |z| cur.compose(&z)));
        let _ = inc.set_estimate(t, est);
    }
}
