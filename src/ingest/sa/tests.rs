use super::*;

const SA: &str = "// SpatialAnalyzer SA 2022.2.0624.7 ( x64 )  \n\
// Points Relative to Coordinate Frame 'A::World'\n\
// AXES = CARTESIAN: X,  Y,  Z (mm)\n\
// Collection,  Group,  Point,  X,  Y,  Z\n\
\n\
Calib Session 1,  O,  O,  1177.588624,  -1244.954220,  -2191.030720\n\
Calib Session 1,  LX,  LX01,  1172.129526,  -1220.054774,  -2191.002675\n\
Calib Session 1,  P,  017,  1012.421000,  -1502.118000,  -2230.417000\n\
Calib Session 1,  P',  017,  1012.402000,  -1501.990000,  -2130.420000\n";

#[test]
fn reads_the_formats_example() {
    let f = parse(SA.as_bytes(), "a.txt").unwrap();
    assert_eq!(f.unit.name, "mm");
    assert!(f.unit_declared);
    assert_eq!(f.points.len(), 4);
    assert!(f.bad_lines.is_empty());
    let p = &f.points[3];
    assert_eq!(p.line, 9);
    assert_eq!(p.collection.as_deref(), Some("Calib Session 1"));
    assert_eq!(p.group.as_deref(), Some("P'"));
    assert_eq!(p.name, "017");
    assert_eq!(p.xyz, [1012.402, -1501.99, -2130.42]);
}

#[test]
fn line_ends_bom_and_tabs_do_not_change_the_points() {
    let base = parse(SA.as_bytes(), "a").unwrap().points;
    let strip_lines = |v: &[RawPoint]| v.iter().map(|p| (p.name.clone(), p.group.clone(), p.xyz)).collect::<Vec<_>>();
    for variant in [
        SA.replace('\n', "\r\n"),
        SA.replace('\n', "\r"),
        format!("\u{feff}{SA}"),
        SA.replace(",  ", "\t"),
        SA.replace('\n', "  \n"),
    ] {
        let f = parse(variant.as_bytes(), "v").unwrap();
        assert_eq!(strip_lines(&f.points), strip_lines(&base), "variant {variant:?}");
        assert_eq!(
            f.points.iter().map(|p| p.line).collect::<Vec<_>>(),
            base.iter().map(|p| p.line).collect::<Vec<_>>()
        );
    }
}

#[test]
fn units_convert_to_mm_exactly_for_decimal_units() {
    let m = SA.replace("(mm)", "(m)").replace("1177.588624", "1.177588624");
    let f = parse(m.as_bytes(), "m").unwrap();
    assert_eq!(f.points[0].xyz[0], 1177.588624);
    let cm = SA.replace("(mm)", "(cm)").replace("1177.588624", "117.7588624");
    assert_eq!(parse(cm.as_bytes(), "cm").unwrap().points[0].xyz[0], 1177.588624);
    let inch = SA.replace("(mm)", "(in)").replace("1177.588624", "10");
    assert!((parse(inch.as_bytes(), "in").unwrap().points[0].xyz[0] - 254.0).abs() < 1e-12);
    assert_eq!(shift_decimal("-1.5e-2", 3).unwrap().parse::<f64>().unwrap(), -15.0);
}

#[test]
fn name_formats_without_format_line() {
    let two = "O,  O,  1,  2,  3\nP,  017,  4,  5,  6\n";
    let f = parse(two.as_bytes(), "g").unwrap();
    assert_eq!(f.points[1].group.as_deref(), Some("P"));
    assert_eq!(f.points[1].name, "017");
    assert!(!f.unit_declared);
    assert!(f.warnings.iter().any(|w| w.contains("mm assumed")));
    let one = "O,  1,  2,  3\n017',  4,  5,  6\n";
    let f = parse(one.as_bytes(), "p").unwrap();
    assert_eq!(f.points[1].name, "017'");
    assert_eq!(f.points[1].group, None);
    let none = "1,  2,  3\n4,  5,  6\n";
    let f = parse(none.as_bytes(), "n").unwrap();
    assert_eq!(f.points[1].name, "2");
    // names with spaces, brackets, plus, dash and quote
    let odd = "Grp (a) [b] + c - d,  P'1 x,  1,  2,  3\n";
    let f = parse(odd.as_bytes(), "odd").unwrap();
    assert_eq!(f.points[0].group.as_deref(), Some("Grp (a) [b] + c - d"));
    assert_eq!(f.points[0].name, "P'1 x");
}

#[test]
fn uncertainty_and_extra_columns() {
    let t = "// AXES = CARTESIAN: X,  Y,  Z (mm)\n// Point,  X,  Y,  Z,  Ux,  Uy,  Uz,  Temp\nO,  1,  2,  3,  0.01,  0.02,  0.03,  20.1\n";
    let f = parse(t.as_bytes(), "u").unwrap();
    assert_eq!(f.points[0].sigma(), Some([0.01, 0.02, 0.03]));
    assert!(f.warnings.iter().any(|w| w.contains("Temp")));
}

#[test]
fn bad_lines_are_rejected_with_reasons() {
    let t = format!(
        "{SA}Calib Session 1,  P,  018,  abc,  1,  2\nCalib Session 1,  P,  019,  NaN,  1,  2\nCalib Session 1,  P,  020,  inf,  1,  2\nCalib Session 1,  P,  021,  1.5,  -3"
    );
    let f = parse(t.as_bytes(), "bad").unwrap();
    assert_eq!(f.points.len(), 4);
    assert_eq!(f.bad_lines.len(), 4);
    assert!(f.bad_lines[0].reason.contains("not a number"));
    assert_eq!(f.bad_lines[0].name.as_deref(), Some("018"));
    assert_eq!(f.bad_lines[0].line, 10);
    assert!(f.bad_lines[1].reason.contains("not a finite number"));
    assert!(f.bad_lines[2].reason.contains("not a finite number"));
    assert!(f.bad_lines[3].reason.contains("truncated"), "{}", f.bad_lines[3].reason);
}

#[test]
fn fatal_file_problems() {
    assert!(matches!(parse(&b""[..], "e"), Err(SaError::Empty { .. })));
    assert!(matches!(parse(&b"  \n\n"[..], "e"), Err(SaError::Empty { .. })));
    assert!(matches!(parse(&b"\x89PNG\r\n\x1a\n\0\0"[..], "b"), Err(SaError::Binary { .. })));
    let e = parse(SA.replace("(mm)", "(furlong)").as_bytes(), "u.txt").unwrap_err();
    assert!(e.to_string().contains("u.txt, line 3") && e.to_string().contains("furlong"), "{e}");
    assert!(matches!(parse(&b"// only a comment\n"[..], "c"), Err(SaError::NoPoints { .. })));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 2000, ..Default::default() })]
    /// No input makes the parser panic.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..400)) {
        let _ = parse_bytes(&bytes, "fuzz");
    }

    /// Nor does arbitrary text built from the characters exports are made of.
    #[test]
    fn arbitrary_export_like_text_never_panics(s in "[O LXYP'0-9.,eE+\\-\t\r\n/()a-z]{0,300}") {
        let _ = parse_bytes(s.as_bytes(), "fuzz");
    }
}
