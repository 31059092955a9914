//! Result folders are replaced whole, and never written where the user did not mean:
//! no stale file of an earlier run survives, a folder kers-opt did not write is refused
//! unless --force, and the root, home and current folders are refused even with it.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::common::kers;

/// Every file and folder below `dir`, by relative path, with the files' bytes.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Option<Vec<u8>>> {
    fn walk(root: &Path, dir: &Path, m: &mut BTreeMap<PathBuf, Option<Vec<u8>>>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            let rel = p.strip_prefix(root).unwrap().to_path_buf();
            if p.is_dir() {
                m.insert(rel, None);
                walk(root, &p, m);
            } else {
                m.insert(rel, Some(std::fs::read(&p).unwrap()));
            }
        }
    }
    let mut m = BTreeMap::new();
    walk(dir, dir, &mut m);
    m
}

/// The names in a folder (not recursive).
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// A folder with the user's own files: one at the top, a dotfile, and a sub-folder.
/// `init mine --from charge --out d`, which must succeed.
fn init_mine(d: &Path) {
    let o = kers(&[
        "init",
        "mine",
        "--from",
        "charge",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

fn users_folder(d: &Path) {
    std::fs::create_dir_all(d.join("notes")).unwrap();
    std::fs::write(d.join("thesis.tex"), "my thesis\n").unwrap();
    std::fs::write(d.join(".hidden"), "keep me\n").unwrap();
    std::fs::write(d.join("notes/todo.txt"), "write chapter 3\n").unwrap();
}

#[test]
fn a_second_run_with_fewer_outputs_leaves_no_file_of_the_first() {
    let base = common::temp_dir("stale");
    let out = base.join("solve");
    let fresh = base.join("fresh");
    let solve = |dir: &Path, extra: &[&str]| {
        let mut a = vec!["solve", "min-time-charge", "--out", dir.to_str().unwrap()];
        a.extend(extra);
        let o = kers(&a);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    // All ratios: a profile for every solved ratio.
    solve(&out, &[]);
    let first = names(&out);
    assert!(
        first.iter().any(|n| n == "profile_cft0_gear7.csv")
            && first.iter().any(|n| n == "profile_cft3_gear7.csv"),
        "{first:?}"
    );
    // Then ratio 3 only: the folder holds what a fresh run of that writes, nothing else.
    solve(&out, &["--cft", "3"]);
    solve(&fresh, &["--cft", "3"]);
    let second = names(&out);
    assert_eq!(second, names(&fresh), "stale files of the first run remain");
    assert!(
        !second.iter().any(|n| n == "profile_cft0_gear7.csv"),
        "{second:?}"
    );
    assert!(second.iter().any(|n| n == ".kers-opt"), "{second:?}");
    // No staging folder is left beside it.
    assert_eq!(names(&base), ["fresh", "solve"]);
    let _ = std::fs::remove_dir_all(base);
}

/// Every command that writes a results folder, with arguments that make it quick (the
/// refusals come before any work, so even `compare` and `report seed` return at once).
fn results_commands(out: &str, shard: &str) -> Vec<Vec<String>> {
    let with_out = |a: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = a.iter().map(|s| s.to_string()).collect();
        v.extend(["--out".to_string(), out.to_string()]);
        v
    };
    vec![
        with_out(&["simulate", "charge"]),
        with_out(&["static", "charge"]),
        with_out(&["solve", "min-time-charge", "--cft", "3"]),
        with_out(&["tune", "charge", "--controller", "p", "--quiet"]),
        with_out(&[
            "sweep",
            "charge",
            "--controller",
            "p",
            "--kp",
            "5:200:3",
            "--quiet",
        ]),
        with_out(&["compare", "min-time-charge", "--cft", "3"]),
        with_out(&["pareto", "min-time-charge", "--cft", "3", "--points", "2"]),
        with_out(&["report", "seed"]),
        with_out(&[
            "design",
            "min-time-charge",
            "--cft",
            "3",
            "--vary",
            "params.mass_kg=700:800:2",
            "--quiet",
        ]),
        with_out(&[
            "closed-loop",
            "min-time-charge",
            "--cft",
            "3",
            "--scenarios",
            "nominal",
            "--controller",
            "open-loop",
            "--quiet",
        ]),
        vec!["merge".into(), out.into(), shard.into()],
    ]
}

#[test]
fn a_folder_kers_opt_did_not_write_is_refused_and_left_byte_identical() {
    let base = common::temp_dir("unmarked");
    let d = base.join("mine");
    users_folder(&d);
    let before = tree(&d);
    let listing = names(&base);
    let shard = base.join("no-such-shard");
    let ds = d.to_str().unwrap();
    for args in results_commands(ds, shard.to_str().unwrap()) {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = kers(&a);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        let option = if args[0] == "merge" { "OUT" } else { "--out" };
        for needle in [
            option,
            ds,
            "an empty or new folder, or one kers-opt wrote (it has a .kers-opt marker)",
            "pass --force to replace it",
        ] {
            assert!(err.contains(needle), "{args:?}: {needle:?} not in {err}");
        }
        assert_eq!(tree(&d), before, "{args:?} touched the folder");
        assert_eq!(names(&base), listing, "{args:?} left something beside it");
    }
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn force_replaces_a_folder_kers_opt_did_not_write() {
    let base = common::temp_dir("force");
    let d = base.join("mine");
    users_folder(&d);
    let fresh = base.join("fresh");
    for dir in [&d, &fresh] {
        let o = kers(&[
            "static",
            "charge",
            "--out",
            dir.to_str().unwrap(),
            "--force",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // Only the run's files, byte for byte what a fresh run writes; the user's are gone.
    assert_eq!(tree(&d), tree(&fresh));
    assert!(!d.join("thesis.tex").exists() && d.join(".kers-opt").is_file());
    let marker = std::fs::read_to_string(d.join(".kers-opt")).unwrap();
    assert!(marker.contains("static"), "{marker}");
    // A folder with the marker needs no --force; an empty folder neither.
    kers_folder(&d);
    let empty = base.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    kers_folder(&empty);
    assert_eq!(names(&base), ["empty", "fresh", "mine"]);
    let _ = std::fs::remove_dir_all(base);
}

/// Runs `static charge --out OUT --force` in `cwd` with HOME set to `home`.
fn static_in(cwd: &Path, home: &Path, out: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kers-opt"))
        .args(["static", "charge", "--out", out, "--force"])
        .current_dir(cwd)
        .env("HOME", home)
        .output()
        .unwrap()
}

#[test]
fn root_home_and_current_folder_are_refused_even_with_force() {
    let base = common::temp_dir("protected");
    let home = base.join("home");
    let cwd = home.join("work").join("project");
    users_folder(&cwd);
    std::fs::write(home.join(".profile"), "# mine\n").unwrap();
    let before = tree(&base);
    let root_before = names(Path::new("/"));
    for (out, what) in [
        ("/", "the root folder"),
        (home.to_str().unwrap(), "your home folder"),
        (".", "the current folder"),
        (cwd.to_str().unwrap(), "the current folder"),
        ("..", "a folder that contains the current folder"),
    ] {
        let o = static_in(&cwd, &home, out);
        let err = stderr(&o);
        // Clean up first, should a regression have written into `/`.
        let root_now = names(Path::new("/"));
        for n in root_now.iter().filter(|n| !root_before.contains(n)) {
            let p = Path::new("/").join(n);
            if p.is_file() {
                let _ = std::fs::remove_file(&p);
            }
        }
        assert_eq!(o.status.code(), Some(2), "--out {out}: {err}");
        assert!(
            err.contains("--out") && err.contains(what) && err.contains("not even with --force"),
            "--out {out}: {err}"
        );
        assert_eq!(root_now, root_before, "--out {out} wrote into /");
        assert_eq!(tree(&base), before, "--out {out} touched the files");
    }
    // The same without --force, on a non-empty current folder.
    let o = Command::new(env!("CARGO_BIN_EXE_kers-opt"))
        .args(["simulate", "charge", "--out", "."])
        .current_dir(&cwd)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(tree(&base), before);
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn a_folder_holding_the_runs_inputs_is_not_replaced() {
    let base = common::temp_dir("inputs");
    let d = base.join("run");
    // A problem file inside a kers-opt folder: replacing the folder would delete it.
    let o = kers(&["simulate", "charge", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    init_mine(&d);
    let before = tree(&d);
    let problem = d.join("mine.json");
    let o = kers(&[
        "simulate",
        problem.to_str().unwrap(),
        "--out",
        d.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("mine.json"), "{}", stderr(&o));
    assert_eq!(tree(&d), before);
    // merge into a folder that holds a shard.
    let shards = base.join("shards");
    let part = shards.join("1");
    common::small_sweep(&part);
    let before = tree(&shards);
    let o = kers(&[
        "merge",
        shards.to_str().unwrap(),
        part.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(tree(&shards), before);
    let _ = std::fs::remove_dir_all(base);
}

/// A folder kers-opt wrote (it has the marker).
fn kers_folder(d: &Path) {
    let o = kers(&["static", "charge", "--out", d.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `closed-loop` of p:50 on `min-dissipation-charge`, j = 3, against a scenario file.
fn closed_loop_on<'a>(scenarios: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "closed-loop",
        "min-dissipation-charge",
        "--cft",
        "3",
        "--scenarios",
        scenarios,
        "--controller",
        "p:50",
    ];
    a.extend_from_slice(extra);
    a
}

/// The subcommands `kers-opt --help` lists.
fn subcommands() -> Vec<String> {
    let o = kers(&["--help"]);
    let h = String::from_utf8_lossy(&o.stdout).to_string();
    h.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// Every command run with each file it reads inside its output folder: each names the
/// input and leaves the folder byte-identical. The commands that read no file are listed
/// too, so that a new command fails here until its inputs are tested.
#[test]
fn every_file_a_command_reads_is_refused_in_its_output_folder() {
    let base = common::temp_dir("every-input");
    let d = base.join("scen");
    kers_folder(&d);
    let o = kers(&[
        "init",
        "mine",
        "--from",
        "min-time-charge",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plants = d.join("plants.json");
    std::fs::write(
        &plants,
        r#"{"scenarios": [{"name": "hot", "friction_factor": 0.9}]}"#,
    )
    .unwrap();
    let part = d.join("part");
    common::small_sweep(&part);
    let (ds, problem, plants_s, part_s) = (
        d.to_str().unwrap(),
        d.join("mine.json"),
        plants.to_str().unwrap(),
        part.to_str().unwrap(),
    );
    let ps = problem.to_str().unwrap();
    // A lap problem, a race line, and a lap problem whose lap.track is that race line.
    let o = kers(&["init", "my-lap", "--from", "lap", "--out", ds]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = d.join("line.csv");
    std::fs::write(&line, kers_opt::lap::track::BUILT_IN[2].1).unwrap();
    // Outside the folder, so that the race line is the one input inside.
    let lap_on_line = base.join("on-line.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("my-lap.json")).unwrap()).unwrap();
    v["lap"]["track"] = line.to_str().unwrap().into();
    std::fs::write(&lap_on_line, v.to_string()).unwrap();
    let (lap_ps, line_s, on_line_s) = (
        d.join("my-lap.json"),
        line.to_str().unwrap(),
        lap_on_line.to_str().unwrap(),
    );
    let lap_ps = lap_ps.to_str().unwrap();
    let runs: Vec<(Vec<&str>, &str)> = vec![
        (vec!["lap", lap_ps, "--strategy", "none"], lap_ps),
        (
            vec!["lap", "lap", "--track", line_s, "--strategy", "none"],
            line_s,
        ),
        (vec!["lap", on_line_s, "--strategy", "none"], line_s),
        (vec!["simulate", ps], ps),
        (vec!["solve", ps, "--cft", "3"], ps),
        (vec!["tune", ps, "--controller", "p", "--quiet"], ps),
        (
            vec![
                "sweep",
                ps,
                "--controller",
                "p",
                "--kp",
                "5:200:3",
                "--quiet",
            ],
            ps,
        ),
        (vec!["compare", ps, "--cft", "3"], ps),
        (vec!["pareto", ps, "--cft", "3", "--points", "2"], ps),
        (
            vec![
                "design",
                ps,
                "--cft",
                "3",
                "--vary",
                "params.mass_kg=700:800:2",
            ],
            ps,
        ),
        (
            vec![
                "closed-loop",
                ps,
                "--scenarios",
                "nominal",
                "--controller",
                "p:50",
            ],
            ps,
        ),
        (closed_loop_on(plants_s, &[]), plants_s),
        (vec!["merge", ds, part_s], part_s),
    ];
    let reads_no_file = ["static", "report", "problems", "init", "schema"];
    for c in subcommands() {
        assert!(
            reads_no_file.contains(&c.as_str()) || runs.iter().any(|(a, _)| a[0] == c),
            "{c}: test the files it reads here, or list it as reading none"
        );
    }
    let before = tree(&d);
    let listing = names(&base);
    for (args, input) in &runs {
        let mut a = args.clone();
        if a[0] != "merge" {
            a.extend(["--out", ds]);
        }
        let o = kers(&a);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {err}");
        let option = if a[0] == "merge" { "OUT" } else { "--out" };
        for needle in [option, ds, "does not hold the input", input] {
            assert!(err.contains(needle), "{a:?}: {needle:?} not in {err}");
        }
        assert_eq!(tree(&d), before, "{a:?} touched the folder");
        assert_eq!(names(&base), listing, "{a:?} left something beside it");
    }
    // --force does not lift the refusal, so it is not offered, in a folder kers-opt did
    // not write either.
    let o = kers(&closed_loop_on(plants_s, &["--out", ds, "--force"]));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(tree(&d), before);
    std::fs::remove_file(d.join(".kers-opt")).unwrap();
    let o = kers(&closed_loop_on(plants_s, &["--out", ds]));
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("does not hold the input") && !err.contains("--force"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(base);
}

/// A marker kers-opt wrote, from any version, or whose line end became CRLF on the way,
/// still lets the next run replace the folder.
#[test]
fn any_versions_marker_lets_a_run_replace_its_folder() {
    let base = common::temp_dir("marker-versions");
    let d = base.join("old");
    for line in [
        "written by kers-opt 0.0.1 solve: an older wording\n",
        "written by kers-opt 0.1.0 static: the next run that writes here replaces this folder whole\r\n",
    ] {
        kers_folder(&d);
        std::fs::write(d.join(".kers-opt"), line).unwrap();
        std::fs::write(d.join("stale.txt"), "from an earlier run").unwrap();
        let o = kers(&["static", "charge", "--out", d.to_str().unwrap()]);
        assert!(o.status.success(), "{line:?}: {}", stderr(&o));
        assert!(!d.join("stale.txt").exists(), "{line:?}");
    }
    let _ = std::fs::remove_dir_all(base);
}

/// The default results folder is checked the same way: a scenario file saved in
/// results/<problem>/closed-loop/ survives a run that would write there.
#[test]
fn a_scenario_file_in_the_default_folder_is_not_deleted() {
    let base = common::temp_dir("default-input");
    let d = base.join("results/min-dissipation-charge/closed-loop");
    kers_folder(&d);
    std::fs::write(d.join("plants.json"), r#"{"scenarios": [{}]}"#).unwrap();
    let before = tree(&base);
    let o = Command::new(env!("CARGO_BIN_EXE_kers-opt"))
        .args(closed_loop_on(
            "results/min-dissipation-charge/closed-loop/plants.json",
            &[],
        ))
        .current_dir(&base)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("plants.json"), "{}", stderr(&o));
    assert_eq!(tree(&base), before);
    let _ = std::fs::remove_dir_all(base);
}

/// A symbolic link in the folder is deleted with it, wherever it points: refused too.
#[cfg(unix)]
#[test]
fn a_linked_input_in_the_folder_is_refused() {
    let base = common::temp_dir("linked-input");
    let d = base.join("run");
    kers_folder(&d);
    let real = base.join("plants.json");
    std::fs::write(&real, r#"{"scenarios": [{}]}"#).unwrap();
    std::os::unix::fs::symlink(&real, d.join("plants.json")).unwrap();
    let link = d.join("plants.json");
    let o = kers(&closed_loop_on(
        link.to_str().unwrap(),
        &["--out", d.to_str().unwrap()],
    ));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(d.join("plants.json").exists());
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn init_writes_its_two_files_and_leaves_the_folder_alone() {
    let d = common::temp_dir("init-folder");
    users_folder(&d);
    let before = tree(&d);
    init_mine(&d);
    let mut after = tree(&d);
    assert!(after.remove(Path::new("mine.json")).is_some());
    assert!(after.remove(Path::new("mine.md")).is_some());
    assert_eq!(after, before, "init touched the folder's other files");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_problem_name_cannot_send_the_default_folder_elsewhere() {
    let base = common::temp_dir("name");
    std::fs::create_dir_all(&base).unwrap();
    let t = kers_opt::template::template("x", "charge").unwrap();
    for name in ["../../escaped", "/", "a/b", "..", ""] {
        let mut v: serde_json::Value = serde_json::from_str(&t.json).unwrap();
        v["name"] = name.into();
        let f = base.join("p.json");
        std::fs::write(&f, v.to_string()).unwrap();
        let cwd = base.join("cwd");
        std::fs::create_dir_all(&cwd).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_kers-opt"))
            .args(["simulate".as_ref(), f.as_os_str()])
            .current_dir(&cwd)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "name {name:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("name"), "{}", stderr(&o));
        assert_eq!(names(&cwd), Vec::<String>::new(), "name {name:?}");
        assert_eq!(names(&base), ["cwd", "p.json"], "name {name:?}");
    }
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn every_results_command_documents_force() {
    for args in results_commands("x", "y") {
        let o = kers(&[args[0].as_str(), "--help"]);
        let h = String::from_utf8_lossy(&o.stdout);
        assert!(
            h.contains("--force") && h.contains(".kers-opt") && h.contains("replaced whole"),
            "{} --help does not explain --force:\n{h}",
            args[0]
        );
    }
}

#[test]
fn a_failed_run_into_a_new_folder_leaves_nothing_not_even_its_parents() {
    let base = common::temp_dir("failed-new");
    std::fs::create_dir_all(&base).unwrap();
    let out = base.join("a/b/run");
    // The integrator's step budget runs out after the folder was staged.
    let o = kers(&[
        "simulate",
        "charge",
        "--set",
        "integrator.max_steps=3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    // A merge whose shard is missing.
    let o = kers(&[
        "merge",
        out.to_str().unwrap(),
        base.join("no-shard").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(names(&base), Vec::<String>::new());
    let _ = std::fs::remove_dir_all(base);
}

#[test]
fn a_file_in_the_way_of_the_folder_is_refused_by_name() {
    let base = common::temp_dir("file-in-the-way");
    std::fs::create_dir_all(&base).unwrap();
    let file = base.join("résumé");
    std::fs::write(&file, "a user's file\n").unwrap();
    let listing = names(&base);
    let shown = file.display().to_string();
    for out in [file.join("x"), file.join("y/z")] {
        let os = out.to_str().unwrap();
        let mut commands = results_commands(os, base.join("no-shard").to_str().unwrap());
        for other in [["lap", "lap"], ["init", "mine"]] {
            let args = [&other[..], &["--out", os]].concat();
            commands.push(args.into_iter().map(String::from).collect());
        }
        for args in commands {
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            let o = kers(&a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
            let option = if args[0] == "merge" { "OUT" } else { "--out" };
            let says = format!("{shown} is a file, not a folder");
            for needle in [option, os, says.as_str()] {
                assert!(err.contains(needle), "{args:?}: {needle:?} not in {err}");
            }
            assert_eq!(names(&base), listing, "{args:?} left something beside it");
            assert_eq!(std::fs::read(&file).unwrap(), b"a user's file\n");
        }
    }
    let _ = std::fs::remove_dir_all(base);
}

/// A folder whose `.kers-opt` is not the marker kers-opt writes (a user's file of that
/// name, or a folder) is refused like one without it, by every command, and left alone;
/// `--force` still replaces it.
#[test]
fn a_users_own_kers_opt_file_is_not_the_marker() {
    let base = common::temp_dir("foreign-marker");
    let d = base.join("mine");
    users_folder(&d);
    let shard = base.join("no-such-shard");
    let ds = d.to_str().unwrap();
    for foreign in ["kers-opt settings: my defaults\n", ""] {
        std::fs::write(d.join(".kers-opt"), foreign).unwrap();
        let before = tree(&d);
        for args in results_commands(ds, shard.to_str().unwrap()) {
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            let o = kers(&a);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
            for needle in [
                ds,
                "its .kers-opt file is not the marker kers-opt writes",
                "pass --force to replace it",
            ] {
                assert!(err.contains(needle), "{args:?}: {needle:?} not in {err}");
            }
            assert_eq!(tree(&d), before, "{args:?} touched the folder");
            assert_eq!(names(&base), ["mine"], "{args:?} left something beside it");
        }
    }
    std::fs::remove_file(d.join(".kers-opt")).unwrap();
    std::fs::create_dir(d.join(".kers-opt")).unwrap();
    let o = kers(&["static", "charge", "--out", ds]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(d.join("thesis.tex").exists());
    let o = kers(&["static", "charge", "--out", ds, "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!d.join("thesis.tex").exists() && d.join(".kers-opt").is_file());
    let _ = std::fs::remove_dir_all(base);
}

/// Starts a run that lasts many seconds (closed-loop of every controller over the robust
/// set, on min-dissipation-charge j = 3: about 15 s on 2 cores) into `out`, with the
/// signals at their default action whatever the test runner's are, and `ignored` ignored
/// as `nohup` does, its standard error to `stderr`; returns it once its staging folder
/// exists, and that folder.
#[cfg(unix)]
fn long_run_staged(
    out: &Path,
    ignored: Option<libc::c_int>,
    stderr: std::process::Stdio,
) -> (std::process::Child, PathBuf) {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(env!("CARGO_BIN_EXE_kers-opt"));
    c.args([
        "closed-loop",
        "min-dissipation-charge",
        "--cft",
        "3",
        "--quiet",
        "--out",
    ])
    .arg(out)
    .stdout(std::process::Stdio::null())
    .stderr(stderr);
    // SAFETY: signal() is async-signal-safe, as the code between fork and exec must be.
    unsafe {
        c.pre_exec(move || {
            for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
                let action = if Some(sig) == ignored {
                    libc::SIG_IGN
                } else {
                    libc::SIG_DFL
                };
                libc::signal(sig, action);
            }
            Ok(())
        });
    }
    let mut child = c.spawn().expect("binary runs");
    let name = out.file_name().unwrap().to_string_lossy();
    let staging = out
        .parent()
        .unwrap()
        .join(format!(".{name}.staging-{}", child.id()));
    // Generous: the folder is staged before any work, within a second on a busy host.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !staging.is_dir() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its folder was staged"
        );
        assert!(std::time::Instant::now() < deadline, "no staging folder");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    (child, staging)
}

/// A run ended by SIGINT, SIGTERM or SIGHUP leaves neither its staging folder nor a
/// results folder, nor the parents it made, and an existing folder as it was; it ends by
/// that signal. A signal the run was started ignoring stays ignored.
#[cfg(unix)]
#[test]
fn a_run_stopped_by_a_signal_leaves_nothing() {
    use std::os::unix::process::ExitStatusExt;
    let base = common::temp_dir("signal");
    let kept = base.join("kept");
    kers_folder(&kept);
    let before = tree(&base);
    for (sig, out, ignored) in [
        (libc::SIGINT, base.join("new/deeper/run"), None),
        (libc::SIGTERM, kept.clone(), None),
        (libc::SIGHUP, base.join("run"), None),
        (libc::SIGTERM, base.join("run"), Some(libc::SIGHUP)),
    ] {
        let (child, staging) = long_run_staged(&out, ignored, std::process::Stdio::piped());
        let pid = child.id() as libc::pid_t;
        // SAFETY: kill only sends a signal, to the child this test started.
        if let Some(first) = ignored {
            assert_eq!(unsafe { libc::kill(pid, first) }, 0);
        }
        assert_eq!(unsafe { libc::kill(pid, sig) }, 0);
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.signal(), Some(sig), "{sig}: {:?} {err}", o.status);
        assert!(err.contains("error: stopped by SIG"), "{err}");
        assert!(!staging.exists(), "{sig}: {} left", staging.display());
        assert_eq!(tree(&base), before, "{sig}: the folders changed");
    }
    let _ = std::fs::remove_dir_all(base);
}

/// A signal still ends the run, its staging folder removed, where its message cannot be
/// written (a hung-up terminal, a full disk: here /dev/full).
#[cfg(unix)]
#[test]
fn a_signal_ends_the_run_even_where_its_message_cannot_be_written() {
    use std::os::unix::process::ExitStatusExt;
    let base = common::temp_dir("signal-full");
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full opens");
    let (mut child, staging) = long_run_staged(&base.join("run"), None, full.into());
    // SAFETY: kill only sends a signal, to the child this test started.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) },
        0
    );
    // Generous, as above: the run would last many seconds more.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("the run did not end on SIGTERM");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    assert_eq!(status.signal(), Some(libc::SIGTERM), "{status:?}");
    assert!(!staging.exists(), "{} left", staging.display());
    let _ = std::fs::remove_dir_all(base);
}
