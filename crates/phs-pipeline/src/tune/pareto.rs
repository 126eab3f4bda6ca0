//! The Pareto front of a two-objective tune: the evaluations no other evaluation dominates.

/// The indices (into `points`) of the non-dominated points of `points = [(a, b)]`, both
/// minimized, sorted by `a` (then `b`, then index). A point is dominated when another is no worse
/// in both objectives and better in one; of equal points the first is kept. Non-finite points
/// are never on the front.
pub fn front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].0.is_finite() && points[i].1.is_finite())
        .collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (points[i], points[j]);
        a.0.total_cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(i.cmp(&j))
    });
    // Sorted by the first objective, a point is on the front iff its second objective is below
    // every earlier one's.
    let mut out = Vec::new();
    let mut best_b = f64::INFINITY;
    for i in order {
        if points[i].1 < best_b {
            out.push(i);
            best_b = points[i].1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_of_a_small_set_against_brute_force() {
        let p = vec![
            (3.0, 1.0),
            (1.0, 3.0),
            (2.0, 2.0),
            (2.5, 2.5), // dominated by (2, 2)
            (1.0, 3.0), // equal to point 1: the first is kept
            (4.0, 1.0), // dominated by (3, 1)
            (f64::NAN, 0.0),
        ];
        assert_eq!(front(&p), vec![1, 2, 0]);
        // Brute force: no other point dominates a front point, every other point is dominated
        // (or equal to a front point).
        let dominates = |a: (f64, f64), b: (f64, f64)| a.0 <= b.0 && a.1 <= b.1 && a != b;
        let f = front(&p);
        for &i in &f {
            assert!(!p.iter().any(|&q| dominates(q, p[i])));
        }
        for (i, &q) in p.iter().enumerate().take(6) {
            if !f.contains(&i) {
                assert!(f.iter().any(|&j| dominates(p[j], q) || p[j] == q));
            }
        }
    }
}
