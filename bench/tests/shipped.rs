//! The networks shipped under `models/` load by name and drive: each one
//! that this checkout has takes a short NoCrash route (Training, Empty,
//! route 3, 155 m) to the goal.

use bench::driver::{DriverSpec, SHIPPED};
use bench::record::{self, Results};
use bench::runner::{self, Filter};
use bench::suite::Suite;
use bench::video::Videos;

#[test]
fn each_shipped_network_drives_a_short_route_to_the_goal() {
    let suite = Suite::named("nocrash").unwrap();
    let filter = Filter {
        conditions: vec!["Training".into()],
        tasks: vec!["Empty".into()],
        routes: Some(3..4),
    };
    let mut specs = runner::plan(&suite, &filter, 1, 0);
    specs.truncate(1);
    let mut driven = 0;
    for (name, _, folder) in SHIPPED {
        if !agent::ship::shipped_dir(folder).join("config.ron").exists() {
            continue;
        }
        let spec: DriverSpec = name.parse().unwrap();
        spec.check().unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("episodes.jsonl");
        let results = Results::open(&path).unwrap();
        let make = || spec.build(1);
        runner::run(
            &specs,
            &suite,
            &results,
            1,
            &make,
            Videos::None,
            tmp.path(),
            &|_| {},
        )
        .unwrap();
        drop(results);
        let recs = record::read(&path).unwrap();
        assert!(
            recs[0].success,
            "{name} did not reach the goal: {:?}",
            recs[0]
        );
        driven += 1;
    }
    // The squeeze network is shipped with the project.
    assert!(driven >= 1, "no shipped network found under models/");
}
