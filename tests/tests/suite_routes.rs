//! Every pose pair of every suite has a route in its town: the benchmarks
//! can run all their episodes.

use sim::Town;
use sim::route::{nocrash_timeout_s, plan_spawns};
use sim::suite::PoseLists;

#[test]
fn every_suite_pair_has_a_route() {
    let mut counted = 0;
    for suite in ["nocrash", "corl2017", "corl2017-sam"] {
        let lists = PoseLists::load(&sim::assets::suite_path(suite)).unwrap();
        for (town, tasks) in &lists.poses {
            let t = Town::load(sim::assets::town_path(town)).unwrap();
            for (task, pairs) in tasks {
                assert_eq!(pairs.len(), 25, "{suite} {town} {task}");
                for &(a, b) in pairs {
                    let r = plan_spawns(&t, a, b)
                        .unwrap_or_else(|e| panic!("{suite} {town} {task} {a}-{b}: {e}"));
                    assert!(r.length() > 0.0);
                    assert!(nocrash_timeout_s(r.length()) > 20.0);
                    counted += 1;
                }
            }
        }
    }
    // NoCrash: one list per town; CoRL2017: three; its SAM version: one.
    assert_eq!(counted, 2 * 25 + 2 * 3 * 25 + 2 * 25);
}
