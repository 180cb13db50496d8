//! The order of measurement: poses sequenced to shorten the session's axis travel.
//! The axes move together, so a move takes as long as its slowest axis:
//! `max_j |dq_j| / speed_j`. Nearest neighbour from the first pose, then 2-opt
//! (reversing a stretch while that shortens the tour), as an open path.

/// Travel time of the path `order` through `qs`.
pub fn travel_time(qs: &[Vec<f64>], order: &[usize], speeds: &[f64]) -> f64 {
    order.windows(2).map(|w| hop(&qs[w[0]], &qs[w[1]], speeds)).sum()
}

fn hop(a: &[f64], b: &[f64], speeds: &[f64]) -> f64 {
    a.iter().zip(b).zip(speeds).map(|((x, y), s)| (x - y).abs() / s).fold(0.0, f64::max)
}

/// A short open path through every pose, starting at the first.
pub fn sequence(qs: &[Vec<f64>], speeds: &[f64]) -> Vec<usize> {
    let n = qs.len();
    if n < 3 {
        return (0..n).collect();
    }
    let mut left: Vec<usize> = (1..n).collect();
    let mut order = vec![0];
    while !left.is_empty() {
        let here = order[order.len() - 1];
        let (k, _) = left
            .iter()
            .enumerate()
            .map(|(k, &i)| (k, hop(&qs[here], &qs[i], speeds)))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        order.push(left.remove(k));
    }
    // 2-opt on the open path: reverse order[i..=j] when that shortens it
    let d = |a: usize, b: usize| hop(&qs[a], &qs[b], speeds);
    let mut improved = true;
    let mut rounds = 0;
    while improved && rounds < 50 {
        improved = false;
        rounds += 1;
        for i in 1..n - 1 {
            for j in i + 1..n {
                let before = d(order[i - 1], order[i]) + if j + 1 < n { d(order[j], order[j + 1]) } else { 0.0 };
                let after = d(order[i - 1], order[j]) + if j + 1 < n { d(order[i], order[j + 1]) } else { 0.0 };
                if after < before - 1e-12 {
                    order[i..=j].reverse();
                    improved = true;
                }
            }
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sequence_visits_every_pose_once_and_beats_the_given_order() {
        let qs = crate::plan::halton(&[(-100.0, 100.0), (-50.0, 50.0), (-30.0, 30.0)], 60, 3);
        let speeds = [50.0, 50.0, 10.0];
        let order = sequence(&qs, &speeds);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..60).collect::<Vec<_>>());
        let given: Vec<usize> = (0..60).collect();
        assert!(travel_time(&qs, &order, &speeds) < 0.5 * travel_time(&qs, &given, &speeds));
    }
}
