//! The README is a manual; what it says meta does is checked here, or by the test
//! named beside the claim below. Measured figures live in docs/validation.md with the
//! command that reproduces each.
//!
//! | README claim | checked by |
//! |---|---|
//! | the commands table and the flags it names | `every_command_and_flag_in_the_readme_exists` |
//! | the exit codes table (and `meta --help`) | `the_exit_codes_table_is_the_cli_s` |
//! | the one-stage-at-a-time sequence and its default folders | `the_stage_by_stage_sequence_runs_as_written` |
//! | the number of figures | `the_figure_count_is_the_report_s` |
//! | init, copy a session, `meta run`; a rerun does nothing; any folder, empty environment | `cli_anywhere::init_then_run_on_a_copied_session_and_the_nightly_pipeline_from_root` |
//! | init's files, quoted paths, `frame = "fit"`; cron and systemd units run | `shipped::everything_meta_init_writes_runs_from_a_folder_with_spaces`, `shipped::the_shipped_*` |
//! | every shipped pipeline runs; a nightly step exits 4, names the parameter and its change in mm | `shipped::*` |
//! | notes.txt skipped; all rejected is exit 3 naming the unit; UTF-8 refusals | `cli_defects::*`, `text::tests` |
//! | the std meta stands behind (scaled by sqrt(chi2)) in report, figure and history | `cli_defects::the_report_stands_behind_the_scaled_std_when_the_sigmas_are_too_small` |
//! | output folders: the marker, refusals (exit 2), the user's files kept | `cli_defects::outputs_meta_did_not_make_or_that_are_its_inputs_are_refused_and_kept`, `cli_defects::a_compensation_in_the_dataset_survives_its_reprocessing`, `atomic::tests` |
//! | machine names in any case, did you mean, `--fix` unknown is exit 2 | `cli_anywhere::machines_are_listed_shown_and_an_unknown_one_names_the_built_ins`, `cli_fit` |
//! | the dataset knows its machine and refuses another | `cli_fit::the_dataset_knows_its_machine_and_refuses_another` |
//! | the lock (exit 5), crash safety, reruns | `cli_run` |
//! | the drift charts' false alarms and detection | `drift_charts`, `nightly::spc::tests` |
//! | figures readable at 1 to 1000 poses and sessions; frames apart in parameters.png | `report::layout_tests`, `nightly::report::tests` |
//! | one order of the ingest settings: flag > dataset.toml > pipeline > default | `pipeline::tests::flags_go_over_a_sessions_dataset_toml_which_goes_over_the_pipeline` |
//! | the gross-error refusal names the ways out | `robust::too_many_gross_errors_is_a_data_error_that_names_the_ways_out` |
//! | a gross error is beyond the threshold, the fence and predicts worse; the misfit is kept | `robust::three_gross_errors_are_named_and_the_machine_does_not_get_worse`, `robust::where_the_model_error_dominates_the_rejection_never_refuses_and_costs_little`, `robust::a_misfit_beyond_the_share_of_rejections_is_kept_not_refused` |
//! | `urdf` links; `machines import` writes a machine that moves as its URDF; refusals | `urdf::*` |
//! | `identify = "auto"`: nested models along the pivoted-QR order, 10-fold CV whatever `--folds`, one standard error; the same model for every sigma times 10 | `model_selection::*` |
//! | the CV curve and the held list in the report | `shipped::tiago_pro_runs_as_shipped_and_verifies_on_other_days`, `report::layout_tests` |
//! | `meta export --format urdf`: the calibrated robot, offsets folded into the origins, `measurement` link, refusals, the user's file kept | `urdf_export::*` |
//! | `meta export` to controllers: ISO 230-1 names through the axis lines, limits that say what fits, signs, sign tests, what is not carried | `iso230::*`, `controllers::*`, `cli_export::*` |
//! | `meta plan --nc-dialect`: machine coordinates and each dialect's dwell unit | `nc_dialects::*` |
//! | `meta verify`: the chain kept, the frames identified again, `verify.json` | `cli_verify::a_calibration_carries_over_to_another_session_of_the_machine` |
//! | `verify` pipelines (`pipelines/tiago-pro.toml`) | `shipped::tiago_pro_runs_as_shipped_and_verifies_on_other_days` |
//! | uncertainty.json, tcp_map.parquet, entries without data listed; `[tracker]` weighs the fit; a tolerance's decision and exit 6 / 7 | `cli_uncertainty::*`, `fit::budget::tests`, `fit::conformity::tests`, `uncertainty_coverage` |
//! | `tracker_file`: the tracker in a file of its own, the same as `[tracker]`; both refused | `cli_uncertainty::a_tracker_described_in_a_file_of_its_own_is_the_same_tracker`, `pipeline::tests::a_tracker_file_is_read_beside_the_pipeline_and_not_given_twice` |
//! | ISO 9283 / ISO 230-2 test poses planned, simulated, held for verification, their figures in fit.json and the report; tolerances on them | `iso_sessions::*`, `fit::iso::tests`, `plan::iso::tests`, `accuracy::tests` |
//! | `pipelines/acceptance.toml`: the demo judged against a tolerance, exit 0 / 6 | `shipped::acceptance_runs_as_shipped_and_decides_under_iso_14253_1` |
//! | `meta uncertainty --monte-carlo`: GUM within 10 % of Monte Carlo, the same file for any thread count | `cli_uncertainty::monte_carlo_agrees_with_gum_within_ten_percent_on_simulated_sessions`, `cli_uncertainty::monte_carlo_is_the_same_for_any_thread_count_and_says_what_it_needs` |

use assert_cmd::Command;
use clap::CommandFactory;
use std::path::Path;

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap()
}

/// The rows of the README's table whose header starts with `| {first} |`.
fn table(md: &str, first: &str) -> Vec<Vec<String>> {
    let head = format!("| {first} |");
    let at = md.find(&head).unwrap_or_else(|| panic!("no table `{head}` in the README"));
    md[at..]
        .lines()
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| l.trim_matches('|').split(" | ").map(|c| c.trim().to_string()).collect())
        .collect()
}

/// `--flag` words in `text`.
fn flags(text: &str) -> Vec<String> {
    text.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
        .filter(|w| w.starts_with("--") && w.len() > 2)
        .map(String::from)
        .collect()
}

#[test]
fn every_command_and_flag_in_the_readme_exists() {
    let md = readme();
    let cli = meta::cli::Cli::command();
    let rows = table(&md, "command");
    let mut named = Vec::new();
    for r in &rows {
        let usage = r[0].trim_matches('`');
        let mut words = usage.split_whitespace().skip(1);
        let name = words.next().unwrap_or_else(|| panic!("{usage}"));
        let mut sub =
            cli.find_subcommand(name).unwrap_or_else(|| panic!("README names `meta {name}`, which does not exist"));
        // `meta machines import ...`: the flags are the nested subcommand's
        if let Some(nested) = words.next().and_then(|w| sub.find_subcommand(w)) {
            sub = nested;
        }
        for f in flags(usage) {
            assert!(
                sub.get_arguments().any(|a| a.get_long() == Some(&f[2..])),
                "README: `meta {name} {f}` is not a flag of meta {name}"
            );
        }
        named.push(name.to_string());
    }
    for sub in cli.get_subcommands() {
        assert!(
            named.iter().any(|n| n == sub.get_name()),
            "`meta {}` is missing from the README's table",
            sub.get_name()
        );
    }
    // "More flags: `meta fit --reject-alpha A ...`"
    let more = md.split("More flags:").nth(1).unwrap().split("\n\n").next().unwrap();
    for part in more.split("`meta ").skip(1) {
        let name = part.split_whitespace().next().unwrap();
        let Some(sub) = cli.find_subcommand(name) else { continue };
        let text = part.split('`').next().unwrap();
        for f in flags(text) {
            assert!(sub.get_arguments().any(|a| a.get_long() == Some(&f[2..])), "README: `meta {name} {f}` is no flag");
        }
    }
}

#[test]
fn the_exit_codes_table_is_the_cli_s() {
    let md = readme();
    let rows = table(&md, "code");
    let codes: Vec<(u8, String)> = rows.iter().map(|r| (r[0].parse().unwrap(), r[1].clone())).collect();
    use meta::cli::{
        EXIT_DATA, EXIT_DRIFT, EXIT_FAILURE, EXIT_LOCKED, EXIT_NOT_CONFORMING, EXIT_NOT_PROVEN, EXIT_OK, EXIT_USAGE,
    };
    let expect = [
        (EXIT_OK, "all good"),
        (EXIT_FAILURE, "failure"),
        (EXIT_USAGE, "wrong usage"),
        (EXIT_DATA, "data error"),
        (EXIT_DRIFT, "drift alarm"),
        (EXIT_LOCKED, "holds the lock"),
        (EXIT_NOT_CONFORMING, "does not conform"),
        (EXIT_NOT_PROVEN, "not proven"),
    ];
    assert_eq!(codes.len(), expect.len());
    for ((code, meaning), (c, words)) in codes.iter().zip(expect) {
        assert_eq!(*code, c);
        assert!(meaning.contains(words), "exit {code}: `{meaning}` should say `{words}`");
    }
    let help = Command::cargo_bin("meta").unwrap().arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    for (c, w) in [
        (0, "success"),
        (1, "failure"),
        (2, "wrong usage"),
        (3, "data error"),
        (4, "drift alarm"),
        (5, "lock"),
        (6, "does not conform"),
        (7, "not proven"),
    ] {
        assert!(help.contains(&format!("{c} ")) && help.contains(w), "meta --help names exit {c} ({w}): {help}");
    }
}

#[test]
fn the_stage_by_stage_sequence_runs_as_written() {
    // "The same by hand, one stage at a time (here in this checkout, ...)": in a copy
    // of the checkout's pipelines, line by line, with a program to compensate
    let md = readme();
    let block = md.split("The same by hand").nth(1).unwrap();
    let lines: Vec<&str> = block
        .lines()
        .skip_while(|l| !l.starts_with("    meta "))
        .take_while(|l| l.starts_with("    meta "))
        .map(|l| l.trim().split('#').next().unwrap().trim())
        .collect();
    assert!(lines.len() >= 4, "the sequence: {lines:?}");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir_all(d.join("pipelines")).unwrap();
    std::fs::copy(root.join("pipelines/table3-truth.toml"), d.join("pipelines/table3-truth.toml")).unwrap();
    std::fs::write(d.join("program.csv"), "X,Y,Z,A,B\n-100,-200,-50,2,3\n-20,-600,-200,-5,6\n").unwrap();
    for line in &lines {
        let args: Vec<&str> = line.split_whitespace().skip(1).collect();
        let out = Command::cargo_bin("meta").unwrap().current_dir(d).args(&args).output().unwrap();
        assert!(out.status.success(), "`{line}` failed: {}", String::from_utf8_lossy(&out.stderr));
    }
    // the folders the comments name
    for (line, folder) in
        [("meta ingest data/raw/sim", "data/processed/sim"), ("meta report data/processed/sim", "reports/sim")]
    {
        assert!(lines.contains(&line), "{line} in the README");
        assert!(d.join(folder).is_dir(), "{line} -> {folder}");
    }
    assert!(d.join("reports/sim/report.md").exists());
}

#[test]
fn the_figure_count_is_the_report_s() {
    let md = readme();
    let n = meta::report::figures::all().len();
    let words =
        ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve"];
    let said = format!("{} figures", words.get(n).copied().unwrap_or("many"));
    assert!(md.contains(&said), "the README says `{said}` (the report draws {n})");
    for w in words.iter().filter(|w| **w != words[n]) {
        assert!(!md.contains(&format!("{w} figures (PNG")), "the README says `{w} figures`, the report draws {n}");
    }
}
