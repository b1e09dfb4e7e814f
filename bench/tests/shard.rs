//! Sharded runs: three shards of a NoCrash subset together give exactly the
//! records and the tables of one unsharded run, a shard does not repeat
//! what another recorded, and a shard that does not exist is refused; and
//! repetitions run apart (`--first-rep`) are those of one run.

use std::path::Path;
use std::process::Command;

fn bench(results: &Path, extra: &[&str]) -> std::process::Output {
    bench_reps(results, "1", extra)
}

/// `bench nocrash` of the expert on the subset, `reps` repetitions.
fn bench_reps(results: &Path, reps: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "nocrash",
        "--driver",
        "expert",
        "--conditions",
        "Training,New town",
        "--traffic",
        "Empty,Regular",
        "--routes",
        "0..2",
        "--reps",
        reps,
        "--workers",
        "2",
        "--videos",
        "none",
        "--results",
        results.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(&args)
        .output()
        .unwrap()
}

fn sorted_lines(files: &[std::path::PathBuf]) -> Vec<String> {
    let mut lines: Vec<String> = files
        .iter()
        .flat_map(|f| {
            std::fs::read_to_string(f)
                .unwrap()
                .lines()
                .map(str::to_string)
                .collect::<Vec<_>>()
        })
        .collect();
    lines.sort();
    lines
}

#[test]
fn three_shards_make_one_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, sharded) = (tmp.path().join("whole"), tmp.path().join("sharded"));
    assert!(bench(&whole, &[]).status.success());
    for i in 0..3 {
        let out = bench(&sharded, &["--shard", &format!("{i}/3")]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let (a, b) = (whole.join("nocrash/expert"), sharded.join("nocrash/expert"));
    let whole_files = bench::shard::result_files(&a);
    let shard_files = bench::shard::result_files(&b);
    assert_eq!(whole_files.len(), 1);
    assert_eq!(shard_files.len(), 3, "{shard_files:?}");
    let (x, y) = (sorted_lines(&whole_files), sorted_lines(&shard_files));
    assert_eq!(
        x.len(),
        2 * 2 * (4 + 4),
        "routes × traffic × the 4 training weathers in each town"
    );
    assert_eq!(x, y, "the shards' records are the unsharded run's");
    // The last shard's tables read every shard's file.
    assert_eq!(
        std::fs::read_to_string(a.join("nocrash.csv")).unwrap(),
        std::fs::read_to_string(b.join("nocrash.csv")).unwrap()
    );

    // A shard re-run finds its episodes done; an unsharded run over the
    // shards' directory finds everything done.
    let again = bench(&sharded, &["--shard", "1/3"]);
    assert!(String::from_utf8_lossy(&again.stderr).contains(", 0 to run)"));
    let all = bench(&sharded, &[]);
    assert!(String::from_utf8_lossy(&all.stderr).contains(", 0 to run)"));
}

#[test]
fn a_shard_that_does_not_exist_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = bench(tmp.path(), &["--shard", "3/3"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("shard 3 of 3 does not exist"), "{err}");
}

#[test]
fn later_repetitions_run_alone_are_those_of_one_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, parts) = (tmp.path().join("whole"), tmp.path().join("parts"));
    let run = |dir: &Path, extra: &[&str]| bench_reps(dir, "2", extra);
    let reps = |dir: &Path, extra: &[&str]| {
        let out = run(dir, extra);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    reps(&whole, &[]);
    reps(&parts, &["--first-rep", "1"]);
    let later = sorted_lines(&bench::shard::result_files(&parts.join("nocrash/expert")));
    assert!(
        !later.is_empty() && later.iter().all(|l| l.contains("\"rep\":1")),
        "{later:?}"
    );
    reps(&parts, &[]);
    let a = sorted_lines(&bench::shard::result_files(&whole.join("nocrash/expert")));
    let b = sorted_lines(&bench::shard::result_files(&parts.join("nocrash/expert")));
    assert_eq!(a, b);
    let out = run(&parts, &["--first-rep", "2"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--first-rep 2 is not one of the 2 repetitions"),
        "{err}"
    );
}
