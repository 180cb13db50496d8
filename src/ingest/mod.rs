//! `meta ingest`: raw session folders (SA exports + axis log, or a tracker log and a
//! timed axis log) to measured poses in the machine's base frame.

pub mod axes;
pub mod frame;
pub mod nothing_usable;
pub mod options;
pub mod sa;
pub mod session;
pub mod stage;
pub mod table_session;
pub mod tracker_log;

pub use stage::{Summary, ingest_folder, resolve_options};

use crate::identify::Observation;

/// Split text into (1-based line number, content) for LF, CRLF and CR line ends
/// (a CR directly followed by LF is one line end).
pub fn numbered_lines(text: &str) -> Vec<(usize, &str)> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len() / 48 + 1);
    let mut start = 0;
    for end in memchr::memchr2_iter(b'\n', b'\r', bytes) {
        if end < start {
            continue; // the LF of a CRLF, already consumed
        }
        // Line ends are ASCII, so these are char boundaries.
        out.push((out.len() + 1, &text[start..end]));
        start = if bytes[end] == b'\r' && bytes.get(end + 1) == Some(&b'\n') { end + 2 } else { end + 1 };
    }
    if start < bytes.len() {
        out.push((out.len() + 1, &text[start..]));
    }
    out
}

/// A map keyed by text read from the inputs. A fixed hasher: the inputs are the
/// user's own files, not adversarial, and a fixed one keeps runs reproducible.
pub type FastMap<K, V> = std::collections::HashMap<K, V, foldhash::fast::FixedState>;
pub type FastSet<K> = std::collections::HashSet<K, foldhash::fast::FixedState>;

/// The poses of one set as observations for the identification.
pub fn observations(poses: &[session::PoseRow], set: axes::Set) -> Vec<Observation> {
    poses
        .iter()
        .filter(|p| p.set == set)
        .map(|p| Observation { q: p.q.clone(), y: p.y(), std: None, rot: None, axes: None, cov: None })
        .collect()
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod bad_input_tests;

#[cfg(test)]
mod parser_props;
