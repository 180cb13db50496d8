//! NC programs in a controller's own dialect: moves in machine coordinates and dwells
//! in the dialect's unit. One writer for `meta plan --nc` and for the sign tests of
//! `meta export`.
//!
//! | dialect | machine coordinates | dwell of 3 s | comment |
//! |---|---|---|---|
//! | linuxcnc | `G53 G1 X.. F..` | `G4 P3` (seconds) | `( .. )` |
//! | fanuc (and Haas) | `G53 X..` (rapid: G53 moves at rapid traverse) | `G4 P3000` (ms, no decimal point) | `( .. )` |
//! | sinumerik | `G1 SUPA X.. F..` | `G4 F3` (seconds) | `; ..` |
//! | heidenhain (Klartext) | `L X+.. F.. M91` | `CYCL DEF 9.0 DWELL TIME` / `CYCL DEF 9.1 DWELL 3` | `; ..` |

use std::fmt::Write;

/// A controller's program dialect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dialect {
    /// LinuxCNC (RS274NGC): G53 moves, G4 P in seconds.
    Linuxcnc,
    /// Fanuc and Haas: G53 moves (at rapid), G4 P in milliseconds.
    Fanuc,
    /// Siemens SINUMERIK: SUPA moves, G4 F in seconds.
    Sinumerik,
    /// Heidenhain Klartext: L ... M91 moves, cycle 9 dwell in seconds.
    Heidenhain,
}

impl Dialect {
    pub fn name(self) -> &'static str {
        match self {
            Dialect::Linuxcnc => "linuxcnc",
            Dialect::Fanuc => "fanuc",
            Dialect::Sinumerik => "sinumerik",
            Dialect::Heidenhain => "heidenhain",
        }
    }

    /// The usual file extension of a program.
    pub fn extension(self) -> &'static str {
        match self {
            Dialect::Linuxcnc => "ngc",
            Dialect::Fanuc => "nc",
            Dialect::Sinumerik => "mpf",
            Dialect::Heidenhain => "h",
        }
    }

    /// What the program assumes, for its header.
    fn assumptions(self) -> &'static str {
        match self {
            Dialect::Linuxcnc => "LinuxCNC: G53 moves in machine coordinates (no work offset); G4 P is in seconds",
            Dialect::Fanuc => {
                "Fanuc/Haas: G53 moves in machine coordinates at rapid traverse (G53 ignores the feed); G4 P is in \
                 milliseconds"
            }
            Dialect::Sinumerik => {
                "SINUMERIK: SUPA moves in machine coordinates (frames and offsets off); G4 F is in seconds"
            }
            Dialect::Heidenhain => "Heidenhain Klartext: M91 moves in machine coordinates; cycle 9 dwells in seconds",
        }
    }
}

/// One block of a program.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    Comment(String),
    /// Axis words (name, value in mm or deg) and the feed (mm/min).
    Move(Vec<(String, f64)>, f64),
    /// Dwell, seconds.
    Dwell(f64),
}

/// A comment's text without the characters that would end it early.
fn clean(s: &str) -> String {
    s.replace('(', "[").replace(')', "]").replace(';', ",").replace(['\r', '\n'], " ")
}

/// The program `name` of `blocks` in `dialect`, its header first.
pub fn program(dialect: Dialect, name: &str, header: &str, blocks: &[Block]) -> String {
    let mut s = String::new();
    let comment = |s: &mut String, text: &str| {
        let text = clean(text);
        let _ = match dialect {
            Dialect::Linuxcnc | Dialect::Fanuc => writeln!(s, "({text})"),
            Dialect::Sinumerik | Dialect::Heidenhain => writeln!(s, "; {text}"),
        };
    };
    let pgm: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_uppercase() } else { '_' }).collect();
    match dialect {
        Dialect::Linuxcnc | Dialect::Fanuc => s.push_str("%\n"),
        Dialect::Sinumerik => {}
        Dialect::Heidenhain => {
            let _ = writeln!(s, "BEGIN PGM {pgm} MM");
        }
    }
    for line in header.lines() {
        comment(&mut s, line);
    }
    comment(&mut s, &format!("dialect {}: {}", dialect.name(), dialect.assumptions()));
    match dialect {
        Dialect::Linuxcnc | Dialect::Fanuc => s.push_str("G90 G21 G94\n"),
        Dialect::Sinumerik => s.push_str("G90 G71 G94\n"),
        Dialect::Heidenhain => {}
    }
    for b in blocks {
        match b {
            Block::Comment(c) => comment(&mut s, c),
            Block::Move(words, feed) => {
                let _ = writeln!(s, "{}", move_line(dialect, words, *feed));
            }
            Block::Dwell(t) => match dialect {
                Dialect::Linuxcnc => {
                    let _ = writeln!(s, "G4 P{t}");
                }
                Dialect::Fanuc => {
                    let _ = writeln!(s, "G4 P{}", (t * 1000.0).round() as i64);
                }
                Dialect::Sinumerik => {
                    let _ = writeln!(s, "G4 F{t}");
                }
                Dialect::Heidenhain => {
                    let _ = writeln!(s, "CYCL DEF 9.0 DWELL TIME\nCYCL DEF 9.1 DWELL {t}");
                }
            },
        }
    }
    match dialect {
        Dialect::Linuxcnc | Dialect::Fanuc => s.push_str("M30\n%\n"),
        Dialect::Sinumerik => s.push_str("M30\n"),
        Dialect::Heidenhain => {
            let _ = writeln!(s, "END PGM {pgm} MM");
        }
    }
    if dialect == Dialect::Heidenhain {
        // Klartext numbers every block from 0
        return s.lines().enumerate().map(|(i, l)| format!("{i} {l}\n")).collect();
    }
    s
}

fn move_line(dialect: Dialect, words: &[(String, f64)], feed: f64) -> String {
    let axes = |signed: bool| -> String {
        words
            .iter()
            .map(|(n, v)| if signed { format!("{n}{v:+.4}") } else { format!("{n}{v:.4}") })
            .collect::<Vec<_>>()
            .join(" ")
    };
    match dialect {
        Dialect::Linuxcnc => format!("G53 G1 {} F{feed:.0}", axes(false)),
        Dialect::Fanuc => format!("G53 {}", axes(false)),
        Dialect::Sinumerik => format!("G1 SUPA {} F{feed:.0}", axes(false)),
        Dialect::Heidenhain => format!("L {} F{feed:.0} M91", axes(true)),
    }
}
