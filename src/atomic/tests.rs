use super::*;

const KIND: Kind = Kind { what: "test output", owned: &["x", "y", "old", "new", "figures"], proof: &["x"] };

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn write_replaces_whole_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a/b.txt");
    write(&p, b"one").unwrap();
    write(&p, b"two").unwrap();
    assert_eq!(fs::read(&p).unwrap(), b"two");
    assert_eq!(fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
}

#[test]
fn failed_fill_leaves_target_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("out");
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "1")?)).unwrap();
    let r = replace_dir(&t, KIND, |d| {
        fs::write(d.join("y"), "2")?;
        Err(anyhow::anyhow!("boom"))
    });
    assert!(r.is_err());
    assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "1");
    assert!(!t.join("y").exists());
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_staged_folder_dropped_uncommitted_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("out");
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "1")?)).unwrap();
    {
        let s = Staged::begin(&t, KIND).unwrap();
        fs::write(s.path().join("x"), "2").unwrap();
    }
    assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "1");
    assert_eq!(names(dir.path()), vec!["out"]);
}

#[test]
fn the_swap_replaces_in_one_step_and_leaves_nothing_beside() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("out");
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("old"), "1")?)).unwrap();
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("new"), "2")?)).unwrap();
    assert!(t.join("new").exists() && !t.join("old").exists());
    assert_eq!(names(dir.path()), vec!["out".to_string()]);
    assert!(t.join(MARKER).exists(), "meta marks the folders it makes");
}

#[test]
fn files_meta_did_not_write_are_kept_through_a_replacement() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("out");
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "1")?)).unwrap();
    fs::write(t.join("compensated.csv"), "mine").unwrap();
    fs::create_dir_all(t.join("photos/day1")).unwrap();
    fs::write(t.join("photos/day1/a.jpg"), "jpg").unwrap();
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "2")?)).unwrap();
    assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "2");
    assert_eq!(fs::read_to_string(t.join("compensated.csv")).unwrap(), "mine");
    assert_eq!(fs::read_to_string(t.join("photos/day1/a.jpg")).unwrap(), "jpg");
}

#[test]
fn a_folder_of_the_users_is_refused_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("thesis");
    fs::create_dir_all(&t).unwrap();
    fs::write(t.join("thesis.txt"), "years of work").unwrap();
    let e = replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "1")?)).unwrap_err();
    assert!(e.downcast_ref::<Refused>().is_some(), "{e}");
    assert!(e.to_string().contains("thesis.txt") && e.to_string().contains("meta did not write"), "{e}");
    assert_eq!(fs::read_to_string(t.join("thesis.txt")).unwrap(), "years of work");
    assert_eq!(names(dir.path()), vec!["thesis"]);
    // a file where the folder should be
    let f = dir.path().join("file");
    fs::write(&f, "x").unwrap();
    assert!(replace_dir(&f, KIND, |_| Ok(())).unwrap_err().to_string().contains("is a file"));
    // a folder meta wrote before the marker: known by one of the kind's own files
    let legacy = dir.path().join("legacy");
    fs::create_dir_all(&legacy).unwrap();
    fs::write(legacy.join("x"), "old").unwrap();
    replace_dir(&legacy, KIND, |d| Ok(fs::write(d.join("x"), "new")?)).unwrap();
    assert_eq!(fs::read_to_string(legacy.join("x")).unwrap(), "new");
}

#[test]
fn outputs_that_are_hold_or_lie_inside_an_input_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("raw/s1");
    fs::create_dir_all(&raw).unwrap();
    let inside = raw.join("out");
    for (out, how) in [(&raw, "is"), (&inside, "lies inside"), (&dir.path().join("raw"), "holds")] {
        let e = check_apart(&[("output", out), ("session", &raw)]).unwrap_err().to_string();
        assert!(e.contains(&format!(" {how} the session ")), "{how}: {e}");
    }
    // another spelling of the same folder
    let dotted = dir.path().join("raw/./s1/../s1");
    assert!(check_apart(&[("output", &dotted), ("session", &raw)]).is_err());
    check_apart(&[("output", &dir.path().join("processed/s1")), ("session", &raw)]).unwrap();
}

#[test]
fn leftovers_of_a_dead_run_are_cleaned_and_a_live_runs_are_kept() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("out");
    // a run that died between its renames (the old two-step swap), and one that
    // died while filling: no lock is held on either
    fs::create_dir_all(dir.path().join(".out.old.4000000")).unwrap();
    fs::create_dir_all(dir.path().join(".out.partial.4000001")).unwrap();
    fs::write(dir.path().join(".out.partial.4000001.lock"), "").unwrap();
    // one killed after taking its lock, before making its folder (a kill -9 found it)
    fs::write(dir.path().join(".out.partial.4000003.lock"), "").unwrap();
    // a live run's staging folder: its lock is held
    let live = dir.path().join(".out.partial.4000002");
    fs::create_dir_all(&live).unwrap();
    let held = InUse::take(&live).unwrap();
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "1")?)).unwrap();
    assert!(!dir.path().join(".out.old.4000000").exists());
    assert!(!dir.path().join(".out.partial.4000001").exists());
    assert!(!dir.path().join(".out.partial.4000001.lock").exists());
    assert!(!dir.path().join(".out.partial.4000003.lock").exists(), "a lock without its folder");
    assert!(live.exists(), "a live run's staging folder is not touched");
    assert!(dir.path().join(".out.partial.4000002.lock").exists(), "nor its lock");
    drop(held);
    assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "1");
}

#[test]
fn a_killed_writes_temporary_file_is_removed_by_the_next_write() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("history.parquet");
    let stale = dir.path().join(".history.parquet.tmp.4000003");
    fs::write(&stale, "half").unwrap();
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    fs::File::options().write(true).open(&stale).unwrap().set_modified(old).unwrap();
    // a fresh one of a live process may be a write that has not locked it yet
    let mut live = std::process::Command::new("sleep").arg("30").spawn().unwrap();
    let fresh = dir.path().join(format!(".history.parquet.tmp.{}", live.id()));
    fs::write(&fresh, "live").unwrap();
    // a fresh one of a process that has ended is a killed write's, and goes
    let mut ended = std::process::Command::new("true").spawn().unwrap();
    ended.wait().unwrap();
    let killed = dir.path().join(format!(".history.parquet.tmp.{}", ended.id()));
    fs::write(&killed, "half").unwrap();
    write(&target, b"whole").unwrap();
    assert!(!stale.exists(), "the killed write's file is removed");
    live.kill().unwrap();
    live.wait().unwrap();
    assert!(fresh.exists(), "a young one is left");
    assert_eq!(!killed.exists(), cfg!(target_os = "linux"), "a young one of an ended process goes (Linux)");
    assert_eq!(fs::read(&target).unwrap(), b"whole");
}

#[test]
fn a_name_near_the_limit_still_stages() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("n".repeat(240));
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "1")?)).unwrap();
    replace_dir(&t, KIND, |d| Ok(fs::write(d.join("x"), "2")?)).unwrap();
    assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "2");
    write(&dir.path().join("f".repeat(240)), b"1").unwrap();
}

#[test]
fn a_write_that_fails_names_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-folder");
    fs::write(&file, "x").unwrap();
    let e = write(&file.join("out.parquet"), b"1").unwrap_err().to_string();
    assert!(e.contains(&file.display().to_string()), "{e}");
    let e = replace_dir(&file.join("dataset"), KIND, |_| Ok(())).unwrap_err().to_string();
    assert!(e.contains(&file.display().to_string()), "{e}");
}
