//! What a branch-and-bound run did: lattice size, evaluations and bounds per phase and level,
//! times, the lattice winner and the runner-up.

use crate::search::Scored;
use crate::search::lattice::Lattice;
use serde::{Deserialize, Serialize};

/// What a branch-and-bound run did, besides its [`SearchResult`](crate::search::SearchResult).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Poses in the lattice (what brute force over it would evaluate).
    pub lattice_size: u64,
    /// Lattice translations along x and y, and rotations.
    pub lattice_dims: [usize; 3],
    /// The rotation step, radians.
    pub rotation_step: f64,
    /// ψ evaluations of lattice poses in the main search (the pooled search's descents:
    /// main search and runner-up together).
    pub leaf_evaluations: usize,
    /// ψ evaluations of the runner-up search (the pooled search: of the beam that bounds the
    /// runner-up's ψ from above).
    pub runner_up_evaluations: usize,
    /// ψ evaluations of the refinement below the lattice.
    pub refine_evaluations: usize,
    /// Poses of the coarsest halved maps scored by coarse-to-fine's first steps, whose
    /// distinct best poses seed the pooled search's incumbent (ψ of those maps, 1/16 of the
    /// cells or fewer: not counted as evaluations).
    #[serde(default)]
    pub coarse_scored: usize,
    /// Lower bounds computed (nodes), both searches.
    pub bound_evaluations: u64,
    /// Block terms summed by those bounds (a measure of their cost; one ψ evaluation sums
    /// about as many terms as the two maps have known cells).
    pub bound_terms: u64,
    /// Wall time spent computing bounds, seconds (the pooled search: its three phases, the
    /// evaluations of its descent included).
    pub bound_seconds: f64,
    /// Wall time spent evaluating lattice poses (both searches), seconds (the pooled search:
    /// the incumbent's evaluations' wall time plus the descent's summed over threads).
    pub leaf_seconds: f64,
    /// The pooled search's descent threshold (ψ; 0 node by node).
    #[serde(default)]
    pub threshold: f64,
    /// Whether the pooled search descended a second time (its descent found a pose better
    /// than the incumbent the threshold was set from).
    #[serde(default)]
    pub second_descent: bool,
    /// Memory of the pooled search's tables, bytes (0 node by node).
    #[serde(default)]
    pub table_bytes: usize,
    /// Per node level (index = level, the box side exponent; level 0 = single poses, whose
    /// "bound" is the ψ evaluation itself; the pooled search's stages of one box side summed):
    /// `[nodes bounded, block terms summed, nodes pruned]`.
    pub per_level: Vec<[u64; 3]>,
    /// The lattice winner and its ψ (before refinement).
    pub lattice_best: Option<Scored>,
    /// The best pose far from the winner, when one came within `margin_cap`.
    pub runner_up: Option<Scored>,
    /// False when [`Options::honour_budget`](super::Options::honour_budget) or the request's
    /// deadline stopped the search early.
    pub exact: bool,
    /// Where the deadline stopped the search: the least lower bound of the lattice poses it
    /// had not ruled out (at most the lattice winner's ψ).
    pub open_bound: Option<f64>,
}

impl Stats {
    /// Nothing done yet on `lattice`.
    pub(super) fn empty(lattice: &Lattice) -> Stats {
        Stats {
            lattice_size: lattice.len(),
            lattice_dims: [lattice.nx, lattice.ny, lattice.ntheta],
            rotation_step: lattice.dtheta,
            leaf_evaluations: 0,
            runner_up_evaluations: 0,
            refine_evaluations: 0,
            coarse_scored: 0,
            bound_evaluations: 0,
            bound_terms: 0,
            threshold: 0.0,
            second_descent: false,
            table_bytes: 0,
            per_level: Vec::new(),
            bound_seconds: 0.0,
            leaf_seconds: 0.0,
            lattice_best: None,
            runner_up: None,
            exact: true,
            open_bound: None,
        }
    }
}
