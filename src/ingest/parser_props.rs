//! The parsers of the raw inputs never panic, whatever bytes they are given: a bad
//! file is an error or a rejected line, never a crash.

use crate::machine::Machine;
use proptest::prelude::*;
use std::path::Path;

fn compound5() -> Machine {
    Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml")).unwrap()
}

/// Bytes that look like the files now and then: CSV-ish text with the right headers,
/// broken in random places.
fn csvish(header: &'static str) -> impl Strategy<Value = Vec<u8>> {
    let cell = prop_oneof![
        Just(String::new()),
        "[-+]?[0-9]{0,4}(\\.[0-9]{0,4})?([eE][-+]?[0-9]{1,3})?",
        "[A-Za-z'*\\-]{0,6}",
        "20[0-9]{2}-[0-1][0-9]-[0-3][0-9]T[0-2][0-9]:[0-6][0-9]:[0-6][0-9](\\.[0-9]{1,3})?(Z|[+-][0-9]{2}:?[0-9]{2})?",
        Just("arrive".to_string()),
        Just("leave".to_string()),
        Just("NaN".to_string()),
        Just("\u{feff}".to_string()),
    ];
    let row = proptest::collection::vec(cell, 0..12).prop_map(|c| c.join(","));
    (proptest::collection::vec(row, 0..12), proptest::collection::vec(any::<u8>(), 0..20), any::<bool>()).prop_map(
        move |(rows, junk, crlf)| {
            let nl = if crlf { "\r\n" } else { "\n" };
            let mut s = format!("{header}{nl}{}", rows.join(nl)).into_bytes();
            s.extend(junk);
            s
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..Default::default() })]

    #[test]
    fn the_axis_log_parser_never_panics(bytes in prop_oneof![
        proptest::collection::vec(any::<u8>(), 0..300),
        csvish("pose,X[mm],Y[mm],Z[m],A[deg],B[rad],retract[mm],set"),
    ]) {
        let _ = crate::ingest::axes::parse(&bytes[..], "axes.csv", &compound5());
    }

    #[test]
    fn the_tracker_log_reader_never_panics(
        tracker in prop_oneof![
            proptest::collection::vec(any::<u8>(), 0..200),
            csvish("time,x[mm],y[mm],z[m],ux[mm],uy[mm],uz[mm],temp[C],pressure[hPa],humidity[%]"),
        ],
        axes in prop_oneof![
            proptest::collection::vec(any::<u8>(), 0..200),
            csvish("time,pose,event,X[mm],Y[mm],Z[mm],A[deg],B[rad]"),
        ],
    ) {
        let _ = crate::ingest::tracker_log::convert(&tracker[..], &axes, &compound5(), &Default::default());
    }

    #[test]
    fn the_time_stamp_parser_never_panics(s in prop_oneof![
        "\\PC{0,40}",
        "[0-9]{4}-[0-9]{2}-[0-9]{2}[T ][0-9]{2}:[0-9]{2}:[0-9]{2}(\\.[0-9]{0,12})?(Z|[+-][0-9:]{0,6})?.{0,3}",
    ]) {
        if let Some(ms) = crate::time::parse_stamp(&s) {
            // what it accepts, it writes back to the same instant
            prop_assert_eq!(crate::time::parse_stamp(&crate::time::format_stamp(ms, 0)), Some(ms));
        }
    }

    #[test]
    fn the_expression_parser_never_panics(s in prop_oneof![
        "\\PC{0,60}",
        "[-+*/() 0-9.eE]{0,30}[A-Za-z_][A-Za-z0-9_]{0,4}[-+*/() 0-9.eE]{0,30}",
    ]) {
        let _ = crate::machine::expr::parse(&s);
    }
}
