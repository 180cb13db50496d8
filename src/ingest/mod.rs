//! `meta ingest`: raw session folders (SA exports + axis log) to measured poses in the
//! machine's base frame.

pub mod axes;
pub mod frame;
pub mod output;
pub mod sa;
pub mod session;

use crate::identify::Observation;

/// Split text into (1-based line number, content) for LF, CRLF and CR line ends
/// (a CR directly followed by LF is one line end).
pub fn numbered_lines(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut last_was_cr = false;
    for piece in text.split_inclusive(['\n', '\r']) {
        let content = piece.trim_end_matches(['\n', '\r']);
        if piece == "\n" && last_was_cr {
            last_was_cr = false;
            continue;
        }
        last_was_cr = piece.ends_with('\r');
        out.push((out.len() + 1, content));
    }
    out
}

/// The poses of one set as observations for the identification.
pub fn observations(poses: &[session::PoseRow], set: axes::Set) -> Vec<Observation> {
    poses
        .iter()
        .filter(|p| p.set == set)
        .map(|p| Observation { q: p.q.clone(), y: [p.xyz[0], p.xyz[1], p.xyz[2], p.ijk[0], p.ijk[1], p.ijk[2]] })
        .collect()
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod bad_input_tests;
