//! Fuzzing bench's loaders: suite files and results files
//! (`episodes.jsonl`), the latter also through what reads them afterwards
//! (reopening to resume, the tables, km per infraction). Every mutated
//! input ends in `Ok` or in an error naming the file — never a panic, a
//! hang, or gigabytes asked of the heap. `SAMDRIVE_FUZZ_CASES=100000 cargo
//! test --release -p bench --test fuzz` is the long run.

use std::path::Path;

use bench::record::{self, Results};
use bench::suite::Suite;
use bench::table::{self, Score};
use fuzz::{config, judge, mutate, mutations};
use proptest::prelude::*;

#[global_allocator]
static HEAP: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, fuzz::HEAP_CAP);

/// Four records written by `bench nocrash --driver expert` (see the
/// file's header in `tests/data/README.md`).
const RECORDS: &str = include_str!("data/episodes.jsonl");

/// What `bench` does with a results file: read it, reopen it to resume
/// (which rewrites it without a cut last line), tabulate it.
fn use_results(path: &Path) -> Result<(), record::RecordError> {
    let recs = record::read(path)?;
    drop(Results::open(path)?);
    let suite = Suite::named("nocrash").expect("the shipped suite loads");
    for score in [Score::NoCrash, Score::TrafficLight, Score::TrafficSchool] {
        let t = table::table(&suite, score, &[], &[("run".into(), recs.clone())]);
        let _ = t.markdown(&[]);
        let _ = t.csv();
    }
    let _ = table::km_per_infraction(&recs);
    Ok(())
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn suites(muts in mutations(), corl in any::<bool>()) {
        let name = if corl { "corl2017.ron" } else { "nocrash.ron" };
        let src = std::fs::read(sim::assets::data_root().join("suites").join(name)).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, mutate(&src, &muts)).unwrap();
        judge(name, move || Suite::load(&path).map(|_| ())).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn results_files(muts in mutations()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("episodes.jsonl");
        std::fs::write(&path, mutate(RECORDS.as_bytes(), &muts)).unwrap();
        judge("episodes.jsonl", move || use_results(&path)).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn the_fixture_is_whole_and_tabulates() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episodes.jsonl");
    std::fs::write(&path, RECORDS).unwrap();
    assert_eq!(record::read(&path).unwrap().len(), 4);
    use_results(&path).unwrap();
}
