// samdrive's camera: one pass writes colour (RGB) and the 6-class
// segmentation (u8) for the 200x88 benchmark camera.
//
// On a software rasteriser the fragment work is most of a frame, so what is
// constant over a face (a box face's lighting, its distance fog to within a
// pixel's worth) is computed per vertex, and the ground reads one texel that
// carries colour, class and sunlight together.

struct Globals {
    view_proj: mat4x4<f32>,
    inv_view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    sun_dir: vec4<f32>,      // xyz towards the sun, w = intensity
    sun_color: vec4<f32>,
    zenith: vec4<f32>,
    horizon: vec4<f32>,      // rgb, w = visibility (m)
    params: vec4<f32>,       // ambient, wetness, puddles, rain
    ground: vec4<f32>,       // lo.xy, 1/(hi - lo).xy
    misc: vec4<f32>,         // frame index, texture width, height, cloudiness
    ambient: vec4<f32>,      // rgb: light where the sun does not reach
    ground_sun: vec4<f32>,   // rgb: the sun's light on flat ground
    shade: vec4<f32>,        // shade-height map: west, north edges; width, height in cells
    shadow_ratio: vec4<f32>, // rgb: ambient / (ambient + ground_sun), what a shadow leaves
};

@group(0) @binding(0) var<uniform> g: Globals;
// rgb: albedo; a: class (bits 0..2) and the sun's visibility 0..31 (bits 3..7).
@group(0) @binding(1) var ground_tex: texture_2d<u32>;
// How high the fixed boxes' shade reaches above each cell (shadow.rs).
@group(0) @binding(2) var shade_tex: texture_2d<u32>;
const SHADE_CELL: f32 = 0.5;
const SHADE_UNIT: f32 = 0.25;

struct Out {
    @location(0) color: vec4<f32>,
    @location(1) seg_class: u32,
};

fn hash2(p: vec2<f32>) -> f32 {
    let q = fract(p * vec2<f32>(0.1031, 0.1030));
    let r = q + dot(q, q.yx + 33.33);
    return fract((r.x + r.y) * r.x);
}

fn noise(p: vec2<f32>) -> f32 {
    let i = floor(p);
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    let a = hash2(i);
    let b = hash2(i + vec2<f32>(1.0, 0.0));
    let c = hash2(i + vec2<f32>(0.0, 1.0));
    let d = hash2(i + vec2<f32>(1.0, 1.0));
    return mix(mix(a, b, u.x), mix(c, d, u.x), u.y);
}

fn sky(dir: vec3<f32>) -> vec3<f32> {
    let up = clamp(dir.z, 0.0, 1.0);
    var c = mix(g.horizon.rgb, g.zenith.rgb, pow(up, 0.6));
    // The sun's disc and glow.
    let s = max(dot(normalize(dir), g.sun_dir.xyz), 0.0);
    c += g.sun_color.rgb * g.sun_dir.w * (pow(s, 400.0) * 2.0 + pow(s, 12.0) * 0.25) * (1.0 - g.misc.w * 0.8);
    return c;
}

fn fog_at(world: vec3<f32>) -> f32 {
    let d = distance(world, g.eye.xyz);
    return clamp(1.0 - exp(-3.0 * d / g.horizon.w), 0.0, 1.0);
}

// Rain streaks: thin slanted bright lines falling with the frame index.
fn rain(c: vec3<f32>, frag: vec2<f32>) -> vec3<f32> {
    let cell = vec2<f32>(floor(frag.x / 2.0 + frag.y * 0.15), floor((frag.y + g.misc.x * 9.0) / 11.0));
    let streak = step(1.0 - g.params.w * 0.35, hash2(cell));
    return mix(c, vec3<f32>(0.75, 0.78, 0.82), streak * 0.35);
}

fn finish(c: vec3<f32>, fog: f32, frag: vec2<f32>) -> vec3<f32> {
    var out = mix(c, g.horizon.rgb, fog);
    if (g.params.w > 0.0) {
        out = rain(out, frag);
    }
    return clamp(out, vec3<f32>(0.0), vec3<f32>(1.0));
}

// ---- sky: a full-screen triangle at the far plane, drawn last ----

struct SkyVs {
    @builtin(position) pos: vec4<f32>,
    @location(0) ndc: vec2<f32>,
};

@vertex
fn vs_sky(@builtin(vertex_index) i: u32) -> SkyVs {
    let p = vec2<f32>(f32((i << 1u) & 2u) * 2.0 - 1.0, f32(i & 2u) * 2.0 - 1.0);
    var o: SkyVs;
    o.pos = vec4<f32>(p, 1.0, 1.0);
    o.ndc = p;
    return o;
}

@fragment
fn fs_sky(v: SkyVs) -> Out {
    let far = g.inv_view_proj * vec4<f32>(v.ndc, 1.0, 1.0);
    let dir = normalize(far.xyz / far.w - g.eye.xyz);
    var c = sky(dir);
    if (g.params.w > 0.0) {
        c = rain(c, v.pos.xy);
    }
    var o: Out;
    o.color = vec4<f32>(c, 1.0);
    o.seg_class = 0u;
    return o;
}

// ---- ground: one quad textured with the town's surface map ----

struct GroundVs {
    @builtin(position) pos: vec4<f32>,
    @location(0) world: vec3<f32>,
};

fn ground_texel(xy: vec2<f32>) -> vec4<u32> {
    let uv = (xy - g.ground.xy) * g.ground.zw;
    let size = vec2<f32>(g.misc.y, g.misc.z);
    let texel = vec2<i32>(clamp(vec2<f32>(uv.x, 1.0 - uv.y) * size, vec2<f32>(0.0), size - 1.0));
    return textureLoad(ground_tex, texel, 0);
}

// The class and the sun's visibility packed in a ground texel's alpha.
fn class_of(t: vec4<u32>) -> u32 {
    return t.a & 7u;
}

fn sunlit_of(t: vec4<u32>) -> f32 {
    return f32(t.a >> 3u) / 31.0;
}

// A unit-cube corner of a box instance (centre xyz + yaw, half extents) in
// the world.
fn box_corner(corner: vec3<f32>, centre: vec4<f32>, half: vec3<f32>) -> vec3<f32> {
    let c = cos(centre.w);
    let s = sin(centre.w);
    let l = corner * half;
    return vec3<f32>(centre.x + c * l.x - s * l.y, centre.y + s * l.x + c * l.y, centre.z + l.z);
}

// How far above the shade at `xy` a point at height `z` is, m (below 0: in
// a building's shadow).
fn above_shade(xy: vec2<f32>, z: f32) -> f32 {
    let size = g.shade.zw;
    let cell = vec2<i32>(clamp(vec2<f32>(xy.x - g.shade.x, g.shade.y - xy.y) / SHADE_CELL, vec2<f32>(0.0), size - 1.0));
    return z - f32(textureLoad(shade_tex, cell, 0).r) * SHADE_UNIT;
}

@vertex
fn vs_ground(@location(0) p: vec3<f32>) -> GroundVs {
    var o: GroundVs;
    o.pos = g.view_proj * vec4<f32>(p, 1.0);
    o.world = p;
    return o;
}

@fragment
fn fs_ground(v: GroundVs) -> Out {
    let t = ground_texel(v.world.xy);
    let seg_class = class_of(t);
    let sunlit = sunlit_of(t);
    let albedo = vec3<f32>(t.rgb) / 255.0;
    var c = albedo * (g.ambient.rgb + g.ground_sun.rgb * sunlit);
    // Dry weathers skip the wet shading (it would add nothing).
    if ((seg_class == 3u || seg_class == 2u) && (g.params.y > 0.0 || g.params.z > 0.0)) {
        // Wet surfaces darken and mirror the sky; puddles lie in patches.
        let wet = g.params.y;
        let puddle = smoothstep(0.55, 0.7, noise(v.world.xy * 0.15) * 0.7 + noise(v.world.xy * 0.6) * 0.3) * g.params.z;
        let view = normalize(v.world - g.eye.xyz);
        let refl = sky(reflect(view, vec3<f32>(0.0, 0.0, 1.0)));
        let shine = clamp(wet * 0.35 + puddle * 0.8, 0.0, 0.9);
        c = mix(c * (1.0 - wet * 0.45), refl * 0.8, shine * (0.4 + 0.6 * pow(1.0 - abs(view.z), 3.0)));
    }
    var o: Out;
    o.color = vec4<f32>(finish(c, fog_at(v.world), v.pos.xy), 1.0);
    o.seg_class = seg_class;
    return o;
}

// ---- boxes: every building, tree, pole, curb, light, vehicle and pedestrian ----

struct BoxVs {
    @builtin(position) pos: vec4<f32>,
    @location(0) albedo_fog: vec4<f32>,    // rgb, fog
    @location(1) shade_windows: vec4<f32>, // light on this face without the sun; 1 on a facade with windows
    @location(2) storeys_sun: vec4<f32>,   // along the facade / up in window units; the sun's light; height above the shade
    @location(3) @interpolate(flat) seg_class: u32,
};

@vertex
fn vs_box(
    @location(0) corner: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) centre: vec4<f32>,  // xyz, w = yaw
    @location(3) half: vec4<f32>,    // xyz, w = seg_class
    @location(4) color: vec4<f32>,   // rgb, a = material
) -> BoxVs {
    let c = cos(centre.w);
    let s = sin(centre.w);
    let l = corner * half.xyz;
    let w = box_corner(corner, centre, half.xyz);
    let n = vec3<f32>(c * normal.x - s * normal.y, s * normal.x + c * normal.y, normal.z);
    let material = color.a;
    var shade = g.ambient.rgb;
    let sun = g.sun_dir.w * 1.1 * max(dot(n, g.sun_dir.xyz), 0.0);
    // Sampled a metre out from the face, clear of the box's own shade.
    // Along a vertical edge this is linear in height, so interpolated it
    // puts the shadow line at the right height on the face.
    let margin = above_shade(w.xy + n.xy, w.z);
    if (material > 1.5) {
        shade += vec3<f32>(0.9); // a lit lamp glows
    }
    let facade = material > 0.5 && material < 1.5 && abs(normal.z) < 0.5;
    // Facades: windows 2.6 m apart, one storey (3.1 m) high.
    let along = select(l.y + half.y, l.x + half.x, abs(normal.x) < 0.5);
    var o: BoxVs;
    o.pos = g.view_proj * vec4<f32>(w, 1.0);
    o.albedo_fog = vec4<f32>(color.rgb, fog_at(w));
    o.shade_windows = vec4<f32>(shade, select(0.0, 1.0, facade));
    o.storeys_sun = vec4<f32>(along / 2.6, (l.z + half.z) / 3.1, sun, margin);
    o.seg_class = u32(half.w);
    return o;
}

@fragment
fn fs_box(v: BoxVs) -> Out {
    var albedo = v.albedo_fog.rgb;
    let storeys = v.storeys_sun.xy;
    if (v.shade_windows.w > 0.5) {
        let f = fract(storeys);
        if (f.x > 0.25 && f.x < 0.8 && f.y > 0.35 && f.y < 0.8 && storeys.y > 0.33) {
            albedo = vec3<f32>(0.22, 0.28, 0.36) + 0.1 * hash2(floor(storeys));
        }
    }
    // Lit above the shade line (a quarter-metre of slack for the map's
    // steps), in shadow below it.
    let sunlit = clamp((v.storeys_sun.w + 0.35) / 0.2, 0.0, 1.0);
    let shade = v.shade_windows.rgb + g.sun_color.rgb * (v.storeys_sun.z * sunlit);
    var o: Out;
    o.color = vec4<f32>(finish(albedo * shade, v.albedo_fog.w, v.pos.xy), 1.0);
    o.seg_class = v.seg_class;
    return o;
}

// ---- shadows of what moves: each caster box flattened onto the ground
// along the sun; the stencil darkens a pixel once however many overlap ----

struct ShadowVs {
    @builtin(position) pos: vec4<f32>,
    @location(0) ground_fog: vec3<f32>,  // ground xy, fog
};

@vertex
fn vs_shadow(
    @location(0) corner: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) centre: vec4<f32>,
    @location(3) half: vec4<f32>,
    @location(4) color: vec4<f32>,
) -> ShadowVs {
    let w = box_corner(corner, centre, half.xyz);
    // Along the sun down to 2 cm above the ground (in front of it in depth).
    let p = vec3<f32>(w.xy - g.sun_dir.xy * (w.z / g.sun_dir.z), 0.02);
    var o: ShadowVs;
    o.pos = g.view_proj * vec4<f32>(p, 1.0);
    o.ground_fog = vec3<f32>(p.xy, fog_at(p));
    // The faces turned to the sun cover the shadow exactly once; the others
    // would cover it again, so they are moved behind the near plane and
    // never rasterised.
    let c = cos(centre.w);
    let s = sin(centre.w);
    let n = vec3<f32>(c * normal.x - s * normal.y, s * normal.x + c * normal.y, normal.z);
    if (dot(n, g.sun_dir.xyz) <= 0.0) {
        o.pos = vec4<f32>(0.0, 0.0, -1.0, 1.0);
    }
    return o;
}

@fragment
fn fs_shadow(v: ShadowVs) -> Out {
    // Where a building's shadow already lies, the sun is already gone (the
    // factor is 1 there). No discard: so the stencil test can run before
    // the shader, which then runs once per pixel however many faces and
    // casters overlap there.
    let sunlit = sunlit_of(ground_texel(v.ground_fog.xy));
    // The blend multiplies what is there by this: shadowed over lit ground
    // light (g.shadow_ratio), faded by the fog like the ground under it.
    let dark = mix(vec3<f32>(1.0), g.shadow_ratio.rgb, sunlit);
    var o: Out;
    o.color = vec4<f32>(mix(dark, vec3<f32>(1.0), v.ground_fog.z), 1.0);
    o.seg_class = 0u;
    return o;
}
