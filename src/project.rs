//! `meta init`: a measurement project in the user's own folder, with everything an
//! installed `meta` needs there: pipelines for a built-in machine (every new session
//! under `data/raw`, and nightly drift control), the data and report folders, a
//! README, and cron and systemd units with the absolute paths filled in. Existing
//! files are never overwritten.

use std::path::{Path, PathBuf};

/// What `init` did with each file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Done {
    Written(PathBuf),
    /// The file was there: kept as it is.
    Kept(PathBuf),
}

/// The files of a project for `machine` (a built-in's name) at the absolute folder
/// `dir`, run by the binary `meta` (absolute).
// Long: the texts of the files `meta init` writes, one after another.
pub fn files(dir: &Path, machine: &str, meta: &Path) -> Vec<(PathBuf, String)> {
    let nightly_toml = dir.join("pipelines/nightly.toml");
    // the units run commands: each path quoted for its reader, so that a folder
    // named "My Cell 1" is one argument
    let cron_cmd = format!(
        "{} run {} >> {} 2>&1",
        cron_quote(&meta.to_string_lossy()),
        cron_quote(&nightly_toml.to_string_lossy()),
        cron_quote(&dir.join("data/processed/nightly.log").to_string_lossy())
    );
    let exec_start =
        format!("{} run {}", systemd_quote(&meta.to_string_lossy()), systemd_quote(&nightly_toml.to_string_lossy()));
    let working_dir = systemd_escape(&dir.to_string_lossy());
    let calibrate = format!(
        r#"# Calibrations of machine `{machine}`: `meta run` processes every session folder under
# data/raw that is not processed yet (with the same inputs and settings), oldest
# first, each into data/processed/<session> and reports/<session>. Paths are
# relative to this file.
description = "{machine}: calibration sessions"
mode = "sessions"
machine = "{machine}"        # a built-in (meta machines), or a file: "machines/my.toml"
raw = "../data/raw"
processed = "../data/processed"
reports = "../reports"
seed = 0
folds = 5
bootstrap = 1000
"#
    );
    let nightly = format!(
        r#"# Unattended nightly measurement of machine `{machine}`: the measurement program drops
# one session folder per night under data/nightly, named so that they sort by time
# (2026-12-14T0230). Each run processes the new ones and tracks the geometry's drift.
# Exit codes: 0 all good, 3 a session could not be processed, 4 drift alarm, 5 another
# run holds the lock. Paths are relative to this file.
description = "{machine}: nightly drift"
mode = "nightly"
machine = "{machine}"
raw = "../data/nightly"
processed = "../data/processed/nightly"
reports = "../reports/nightly"
seed = 0
folds = 5
bootstrap = 200

# the base frame identified with the model each night (a `frame` link is added at
# ingest), not built from O and the two axis lines: the drift charts then judge by a
# covariance that holds the frame's share exactly (docs/validation.md, "The base
# frame of nightly sessions")
frame = "fit"

[drift]
# the first `baseline` sessions are the in-control reference; at most one false
# alarm in `arl0` nights
baseline = 10
arl0 = 365
"#
    );
    let cron = format!(
        "# crontab line (crontab -e): the nightly run at 06:00. cron mails the output when the\n\
         # command fails; exit 4 (drift alarm) and 3 (data error) both do.\n\
         0 6 * * * {cron_cmd} || echo \"meta nightly exit $?\"\n"
    );
    let service = format!(
        "# systemd service of the nightly run. Install with meta-nightly.timer:\n\
         #   cp {}/meta-nightly.{{service,timer}} /etc/systemd/system/\n\
         #   systemctl daemon-reload && systemctl enable --now meta-nightly.timer\n\
         [Unit]\nDescription=meta nightly calibration run ({machine}, {working_dir})\nAfter=local-fs.target\n\n\
         [Service]\nType=oneshot\nWorkingDirectory={working_dir}\nExecStart={exec_start}\n\
         # 3 = a session could not be processed, 4 = drift alarm: the unit fails so that\n\
         # OnFailure= or monitoring picks it up; 5 = an earlier run still holds the lock.\n\
         SuccessExitStatus=0\nNice=10\n",
        shell_quote(&dir.join("pipelines").to_string_lossy()),
    );
    let timer = "# Runs meta-nightly.service every night at 06:00, after the measurement program.\n\
                 [Unit]\nDescription=meta nightly calibration run\n\n\
                 [Timer]\nOnCalendar=*-*-* 06:00:00\nPersistent=true\n\n[Install]\nWantedBy=timers.target\n"
        .to_string();
    let readme = format!(
        "# Calibration project: {machine}\n\n\
         Set up by `meta init` ({}). Everything here is yours to edit.\n\n\
         | path | what |\n|---|---|\n\
         | `pipelines/calibrate.toml` | `meta run`: every new session folder under `data/raw` ingested, fitted and reported |\n\
         | `pipelines/nightly.toml` | `meta run pipelines/nightly.toml`: nightly sessions under `data/nightly`, with drift control |\n\
         | `pipelines/nightly.cron`, `pipelines/meta-nightly.service`, `.timer` | scheduling of the nightly run (absolute paths) |\n\
         | `data/raw/<session>/` | a measured session: SA exports + `axes.csv`, or `tracker.log.csv` + `axes.log.csv` |\n\
         | `data/processed/<session>/` | what meta made of it: poses, parameters, verification (parquet, JSON) |\n\
         | `reports/<session>/` | the report: `report.md`, `report.html`, figures |\n\n\
         Calibrate a session:\n\n    cp -r /path/to/session data/raw/2026-12-14-cell1\n    meta run\n\n\
         The machine is meta's built-in `{machine}` (`meta machines show {machine}` prints it).\n\
         To change it, save that output as `pipelines/machines/{machine}.toml`, edit it, and set\n\
         `machine = \"machines/{machine}.toml\"` in the pipelines.\n",
        crate::version::long()
    );
    vec![
        (dir.join("pipelines/calibrate.toml"), calibrate),
        (dir.join("pipelines/nightly.toml"), nightly),
        (dir.join("pipelines/nightly.cron"), cron),
        (dir.join("pipelines/meta-nightly.service"), service),
        (dir.join("pipelines/meta-nightly.timer"), timer),
        (dir.join("README.md"), readme),
    ]
}

/// `s` as one word of a POSIX shell: in single quotes, a quote in it closed, escaped
/// and reopened.
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// `s` as one word of a crontab command: shell-quoted, and `%` (a newline to cron)
/// escaped.
pub fn cron_quote(s: &str) -> String {
    shell_quote(s).replace('%', "\\%")
}

/// `s` with systemd's specifier and variable characters escaped (`%` and `$`).
fn systemd_escape(s: &str) -> String {
    s.replace('%', "%%").replace('$', "$$")
}

/// `s` as one argument of a systemd `ExecStart=`: in double quotes, with `"` and `\`
/// escaped, and systemd's `%` and `$` doubled.
pub fn systemd_quote(s: &str) -> String {
    format!("\"{}\"", systemd_escape(&s.replace('\\', "\\\\").replace('"', "\\\"")))
}

/// The folders of a project.
pub const FOLDERS: [&str; 5] = ["pipelines", "data/raw", "data/nightly", "data/processed", "reports"];

/// Set up a project in `dir` for the built-in `machine`; nothing that exists is
/// overwritten.
pub fn init(dir: &Path, machine: &str, meta: &Path) -> anyhow::Result<Vec<Done>> {
    let Some(machine) = crate::machine::builtin::canonical(machine) else {
        if machine.ends_with(".toml") || machine.contains(['/', '\\']) {
            // init writes pipelines of a built-in; a machine file goes in after
            return Err(crate::error::UsageError(format!(
                "meta init takes a built-in machine ({}), not a machine file: init with the closest one, then copy {machine} into pipelines/machines/ and set `machine = \"machines/<its name>.toml\"` in the pipelines",
                crate::machine::builtin::names()
            ))
            .into());
        }
        return Err(crate::machine::builtin::unknown(machine).into());
    };
    let dir = crate::pipeline::absolute(dir);
    for f in FOLDERS {
        std::fs::create_dir_all(dir.join(f)).map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.join(f).display()))?;
    }
    let mut done = Vec::new();
    for (path, text) in files(&dir, machine, meta) {
        if path.exists() {
            done.push(Done::Kept(path));
            continue;
        }
        crate::atomic::write(&path, text.as_bytes()).map_err(anyhow::Error::from)?;
        done.push(Done::Written(path));
    }
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn init_writes_the_project_and_keeps_what_is_there() {
        let dir = tempfile::tempdir().unwrap();
        let meta = Path::new("/usr/local/bin/meta");
        std::fs::create_dir_all(dir.path().join("pipelines")).unwrap();
        std::fs::write(dir.path().join("pipelines/nightly.toml"), "mine").unwrap();
        let done = init(dir.path(), "compound5", meta).unwrap();
        assert_eq!(std::fs::read_to_string(dir.path().join("pipelines/nightly.toml")).unwrap(), "mine");
        assert!(done.iter().any(|d| matches!(d, Done::Kept(p) if p.ends_with("pipelines/nightly.toml"))));
        let service = std::fs::read_to_string(dir.path().join("pipelines/meta-nightly.service")).unwrap();
        let abs = crate::pipeline::absolute(dir.path());
        assert!(
            service.contains(&format!(
                "ExecStart=\"/usr/local/bin/meta\" run \"{}/pipelines/nightly.toml\"",
                abs.display()
            ))
        );
        for f in FOLDERS {
            assert!(dir.path().join(f).is_dir(), "{f}");
        }
        let p = crate::pipeline::Pipeline::load(&dir.path().join("pipelines/calibrate.toml")).unwrap();
        assert_eq!(p.mode, crate::pipeline::Mode::Sessions);
        assert!(init(dir.path(), "nope", meta).unwrap_err().to_string().contains("built-in machines: compound5"));
    }
}
