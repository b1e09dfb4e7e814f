//! A run's town scenes, prepared before its first episode: every town of
//! the plan, its ground baked under every sun the plan meets there.

use harness::episode::{Assets, Running};
use harness::record::EpisodeSpec;
use harness::runner::{self, Filter};
use harness::suite::Suite;
use sim::render::Renderer;

/// Regression test for the memory steps of a whole NoCrash repetition
/// (issue 19): a worker prepared the new town at its first episode there,
/// and baked a sun at its first frame under it, so a learned driver's run
/// grew by 5–10 % an hour in. Now everything is prepared at the start, and
/// driving frames bakes nothing more.
#[test]
fn every_town_and_sun_of_a_plan_is_baked_before_its_first_episode() {
    let suite = Suite::named("nocrash").unwrap();
    let filter = Filter {
        conditions: vec!["Training".into(), "New town".into()],
        tasks: vec!["Empty".into()],
        routes: Some(0..1),
        ..Default::default()
    };
    let specs = runner::plan(&suite, &filter, 1, 0);
    let plan: Vec<&EpisodeSpec> = specs.iter().collect();
    let assets = Assets::load(&specs).unwrap();
    let mut renderer = Renderer::new().unwrap();
    let scenes = assets.scenes(&renderer, &plan).unwrap();
    assert_eq!(
        scenes.keys().collect::<Vec<_>>(),
        ["Town01", "Town02"],
        "every town of the plan"
    );
    // The training weathers (1, 3, 6 at noon, 8 at sunset) have two suns.
    for (town, scene) in &scenes {
        assert_eq!(scene.suns_baked(), 2, "{town}");
    }
    for spec in &plan {
        let run = Running::start(spec, &suite, assets.towns[&spec.town].clone()).unwrap();
        let weather = &assets.weathers[&spec.key.weather];
        let scene = &scenes[&spec.town];
        renderer.render(scene, run.ep().world(), weather).unwrap();
        assert_eq!(scene.suns_baked(), 2, "a frame baked a new sun");
    }
}
