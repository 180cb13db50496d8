use super::*;

const COMPOUND5: &str = include_str!("../../pipelines/machines/compound5.toml");

fn load(text: &str) -> Result<Machine, MachineError> {
    Machine::from_toml(text, Path::new("bad.toml"))
}

const SMALL: &str = r#"
[machine]
name = "two-axis"

[[joint]]
name = "X"
kind = "prismatic"
range = [-100.0, 100.0]

[[joint]]
name = "A"
kind = "revolute"
range = [-30.0, 30.0]

[[parameter]]
name = "L"
unit = "mm"
nominal = 50.0
identify = true

[[parameter]]
name = "t"
unit = "deg"
nominal = 0.0
identify = true

[[link]]
name = "base"
type = "dh"
theta = "t"
d = "X"
a = "0"
alpha = "90"

[[link]]
name = "arm"
type = "dh"
theta = "A"
d = "0"
a = "L"
alpha = "0"
"#;

#[test]
fn compound5_loads_as_the_paper_gives_it() {
    let m = load(COMPOUND5).unwrap();
    assert_eq!(m.joints.len(), 5);
    assert_eq!(m.links.len(), 7);
    let names: Vec<&str> = m.identified().iter().map(|&i| m.params[i].name.as_str()).collect();
    assert_eq!(
        names,
        [
            "alpha1", "theta1", "alpha2", "theta2", "alpha3", "theta3", "alpha4", "theta4", "alpha5", "theta5",
            "alpha6", "beta6", "L1", "L2", "L3", "L4"
        ]
    );
    assert_eq!(m.params[m.param_index("alpha2").unwrap()].nominal, -90.0);
    assert_eq!(m.params[m.param_index("L4").unwrap()].nominal, 376.68);
    // L2 is one parameter in two cells: d of link 1-2 and d of link 5-6.
    let l2 = m.param_index("L2").unwrap();
    let uses: usize =
        m.links.iter().flat_map(|l| l.fields()).map(|(_, f)| f.params.iter().filter(|(p, _)| *p == l2).count()).sum();
    assert_eq!(uses, 2);
    assert_eq!(m.joints[m.first_joint()].name, "Y");
}

#[test]
fn small_machine_loads() {
    let m = load(SMALL).unwrap();
    assert_eq!(m.joints[0].measure, (-50.0, 50.0));
    assert_eq!(m.sigma, DEFAULT_SIGMA);
}

fn expect_err(text: &str, needles: &[&str]) {
    let e = load(text).expect_err("must be refused").to_string();
    for n in needles {
        assert!(e.contains(n), "message `{e}` should contain `{n}`");
    }
}

#[test]
fn unknown_symbol_names_link_and_field() {
    expect_err(
        &SMALL.replace("a = \"L\"", "a = \"L + Q\""),
        &["bad.toml", "link \"arm\"", "field `a`", "unknown symbol `Q`"],
    );
}

#[test]
fn joint_used_twice_is_refused() {
    expect_err(&SMALL.replace("a = \"L\"", "a = \"L + X\""), &["link \"arm\"", "field `a`", "used twice"]);
}

#[test]
fn non_linear_expression_is_refused() {
    // not linear in the parameters: a product, a quotient or a function of them
    expect_err(&SMALL.replace("a = \"L\"", "a = \"L * t\""), &["link \"arm\"", "field `a`", "non-linear"]);
    expect_err(&SMALL.replace("a = \"L\"", "a = \"L / t\""), &["field `a`", "division by a parameter"]);
    expect_err(&SMALL.replace("theta = \"A\"", "theta = \"A + sin(t)\""), &["field `theta`", "non-linear"]);
    expect_err(&SMALL.replace("theta = \"A\"", "theta = \"A + cot(A)\""), &["field `theta`", "unknown function"]);
}

#[test]
fn fields_may_be_smooth_functions_of_the_joints() {
    // a parameter times a function of the joints, and a function of the joints alone
    let m = load(&SMALL.replace("a = \"L\"", "a = \"L * cos(A) + 2 * sin(A + 30) + X * X / 100\"")).unwrap();
    let arm = &m.links[1];
    let (_, a) = arm.fields().find(|(n, _)| *n == "a").unwrap();
    let (q, p) = ([7.0, 20.0], m.nominal());
    let want = 50.0 * 20f64.to_radians().cos() + 2.0 * 50f64.to_radians().sin() + 0.49;
    assert!((a.value(&p, &q) - want).abs() < 1e-12, "{} vs {want}", a.value(&p, &q));
    assert_eq!(a.joints_read(), vec![0, 1]);
}

#[test]
fn missing_field_is_refused() {
    expect_err(&SMALL.replace("a = \"L\"\n", ""), &["link \"arm\"", "field `a`", "missing"]);
    expect_err(&SMALL.replace("type = \"dh\"\ntheta = \"A\"", "theta = \"A\""), &["link \"arm\"", "field `type`"]);
}

#[test]
fn unit_mismatch_is_refused() {
    expect_err(
        &SMALL.replace("theta = \"A\"", "theta = \"A + L\""),
        &["link \"arm\"", "field `theta`", "unit mismatch", "L is in mm"],
    );
    expect_err(&SMALL.replace("d = \"X\"", "d = \"A\""), &["link \"base\"", "field `d`", "unit mismatch"]);
}

#[test]
fn other_definition_errors() {
    expect_err(&SMALL.replace("unit = \"mm\"", "unit = \"inch\""), &["parameter \"L\"", "unit `inch`"]);
    // an unknown kind or type: the line, the value and the values allowed
    expect_err(
        &SMALL.replace("kind = \"revolute\"", "kind = \"spherical\""),
        &["line 12", "`spherical`", "`prismatic` or `revolute`"],
    );
    expect_err(&SMALL.replace("d = \"X\"", "d = \"0\""), &["joint \"X\"", "no link uses it"]);
    expect_err(
        &SMALL.replace("type = \"dh\"\ntheta = \"A\"", "type = \"xyz\"\ntheta = \"A\""),
        &["unknown variant `xyz`", "`dh`"],
    );
    expect_err("this is = not toml [", &["bad.toml", "not a valid machine definition"]);
}

#[test]
fn joints_out_of_chain_order_are_refused() {
    let x = "[[joint]]\nname = \"X\"\nkind = \"prismatic\"\nrange = [-100.0, 100.0]\n";
    let a = "[[joint]]\nname = \"A\"\nkind = \"revolute\"\nrange = [-30.0, 30.0]\n";
    let swapped = SMALL.replace(x, "XBLOCK").replace(a, x).replace("XBLOCK", a);
    assert_ne!(swapped, SMALL);
    expect_err(&swapped, &["chain order", "X, A"]);
}

#[test]
fn a_deeply_nested_field_is_refused_naming_link_and_field() {
    let deep = format!("{}X{}", "(".repeat(100), ")".repeat(100));
    let text = SMALL.replacen("d = \"X\"", &format!("d = \"{deep}\""), 1);
    let e = load(&text).unwrap_err().to_string();
    assert!(e.contains("link \"base\", field `d`") && e.contains("nested more than"), "{}", &e[..e.len().min(300)]);
}

#[test]
fn the_machine_knows_its_text_and_hash() {
    let m = load(COMPOUND5).unwrap();
    assert_eq!(m.text, COMPOUND5);
    assert_eq!(m.hash(), blake3::hash(COMPOUND5.as_bytes()).to_hex().to_string());
    assert_eq!(m.line_joints(), vec![0, 1], "Y, then X");
    let names: Vec<&str> = m.axis_column_order().iter().map(|&j| m.joints[j].name.as_str()).collect();
    assert_eq!(names, ["X", "Y", "Z", "A", "B"]);
}
