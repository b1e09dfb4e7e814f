//! The networks shipped under `models/` load by name and drive a short
//! NoCrash route (Training, Empty, route 3, 155 m): the squeeze network and
//! SAM to the goal (SAM reached it in all 12 of its benchmark episodes of
//! this route, 4 weathers × 3 repetitions). SAM-NM does not drive it (it
//! stands at the start in all 12: README, "Reproducing SAM"), nor does
//! CILRS (it stands there too, in all 4 episodes of its first repetition:
//! README, "The other methods and the ablations"), nor Res-NM (the same
//! in all 4 of its first repetition), so for those three this test holds
//! only what they do now: the file loads by name and the episode runs to
//! its end without an error.

use bench::driver_spec::{DriverSpec, SHIPPED};
use bench::record::{self, Results};
use bench::runner::{self, Filter, Run};
use bench::suite::Suite;

/// The shipped networks measured to reach this route's goal (add SAM-NM,
/// CILRS and Res-NM here once they drive).
const REACHES_GOAL: [&str; 2] = ["squeeze", "sam"];

#[test]
fn each_shipped_network_drives_a_short_route_to_the_goal() {
    let suite = Suite::named("nocrash").unwrap();
    let filter = Filter {
        conditions: vec!["Training".into()],
        tasks: vec!["Empty".into()],
        routes: Some(3..4),
        ..Default::default()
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
        runner::run(&Run::new(&specs, &suite, &results, 1), &make).unwrap();
        drop(results);
        let recs = record::read(&path).unwrap();
        assert_eq!(recs.len(), 1, "{name}: no record of the episode");
        if REACHES_GOAL.contains(&name) {
            assert!(
                recs[0].success,
                "{name} did not reach the goal: {:?}",
                recs[0]
            );
        }
        driven += 1;
    }
    // The squeeze network is shipped with the project.
    assert!(driven >= 1, "no shipped network found under models/");
}
