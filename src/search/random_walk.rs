//! PLACEHOLDER for the random_walk strategy (being written): evaluates the centre of the space only.

use super::{Evaluator, Problem, SearchObserver, SearchRequest, SearchResult};

/// Runs the strategy (placeholder: one evaluation at the centre of the space).
pub fn search(
    problem: &Problem,
    request: &SearchRequest,
    observer: Option<&mut dyn SearchObserver>,
) -> SearchResult {
    let s = &request.space;
    let mut e = Evaluator::new(problem.objective, request.budget.max(1), observer);
    e.evaluate(s.pose((s.x[0] + s.x[1]) / 2.0, (s.y[0] + s.y[1]) / 2.0, 0.0));
    e.finish(None).expect("one evaluation was made")
}
