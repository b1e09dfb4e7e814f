//! An episode's videos as `--videos` writes them: the bird's-eye GIF with
//! the ego-centred window beside the whole-town map, and the camera GIF.

use std::sync::Arc;

use harness::episode::Assets;
use harness::runner::{self, Filter};
use harness::suite::Suite;
use image::AnimationDecoder;
use sim::expert::Expert;
use sim::render::Renderer;

fn frames(path: &std::path::Path) -> Vec<image::RgbaImage> {
    let f = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    image::codecs::gif::GifDecoder::new(f)
        .unwrap()
        .into_frames()
        .map(|f| f.unwrap().into_buffer())
        .collect()
}

#[test]
fn the_map_video_shows_the_ego_window_beside_the_town() {
    let suite = Suite::named("nocrash").unwrap();
    let filter = Filter {
        conditions: vec!["Training".into()],
        tasks: vec!["Empty".into()],
        routes: Some(3..4),
        ..Default::default()
    };
    let spec = runner::plan(&suite, &filter, 1, 0).remove(0);
    let assets = Assets::load(std::slice::from_ref(&spec)).unwrap();
    let town: Arc<sim::Town> = assets.towns[&spec.town].clone();
    let mut renderer = Renderer::new().unwrap();
    let scene = renderer.prepare(&town).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let written = harness::video::record(
        &spec,
        &suite,
        town.clone(),
        &assets.weathers[&spec.key.weather],
        &mut Expert::default(),
        &mut renderer,
        &scene,
        dir.path(),
    )
    .unwrap();
    assert_eq!(written.len(), 2, "{written:?}");
    let map = frames(&written[0]);
    assert!(written[0].to_string_lossy().ends_with("_map.gif"));
    // The last 30 s at 2 frames/s, and the ending.
    assert!(map.len() > 10 && map.len() <= 61, "{} frames", map.len());
    let whole = sim::map::draw(
        &town,
        &sim::map::MapOptions {
            scale: 1.0,
            spawn_points: false,
            spawn_labels: false,
            legend_lines: 0,
            route: None,
        },
    );
    let f = &map[map.len() / 2];
    assert_eq!(f.width(), whole.width() + 8 + 280);
    // The ego (magenta, outlined) sits low in the middle of its window.
    let (cx, cy) = (whole.width() + 8 + 140, 196);
    let ego = (cx - 4..cx + 4)
        .flat_map(|x| (cy - 6..cy + 6).map(move |y| (x, y)))
        .filter(|&(x, y)| {
            // The GIF's palette moves colours a little.
            let [r, g, b, _] = f.get_pixel(x, y).0;
            r > 200 && g < 70 && b > 140
        })
        .count();
    assert!(ego > 10, "{ego} ego pixels at the window's ego point");
    let cam = frames(&written[1]);
    assert_eq!(cam[0].dimensions(), (800, 176));
}
