// samdrive's camera: one pass writes colour (RGB) and the 6-seg_class
// segmentation (u8) for the 200x88 benchmark camera.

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
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var albedo_tex: texture_2d<f32>;
@group(0) @binding(2) var class_tex: texture_2d<u32>;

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

fn light(albedo: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    let ambient = g.params.x * (0.6 * g.zenith.rgb + 0.4 * vec3<f32>(1.0, 1.0, 1.0));
    let sun = g.sun_color.rgb * g.sun_dir.w * max(dot(n, g.sun_dir.xyz), 0.0);
    return albedo * (ambient + sun * 1.1);
}

fn finish(c: vec3<f32>, world: vec3<f32>, frag: vec2<f32>) -> vec3<f32> {
    let d = distance(world, g.eye.xyz);
    let fog = 1.0 - exp(-3.0 * d / g.horizon.w);
    var out = mix(c, g.horizon.rgb, clamp(fog, 0.0, 1.0));
    // Rain streaks: thin slanted bright lines falling with the frame index.
    let rain = g.params.w;
    if (rain > 0.0) {
        let cell = vec2<f32>(floor(frag.x / 2.0 + frag.y * 0.15), floor((frag.y + g.misc.x * 9.0) / 11.0));
        let streak = step(1.0 - rain * 0.35, hash2(cell));
        out = mix(out, vec3<f32>(0.75, 0.78, 0.82), streak * 0.35);
    }
    return clamp(out, vec3<f32>(0.0), vec3<f32>(1.0));
}

// ---- sky: a full-screen triangle at the far plane ----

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
    var o: Out;
    var c = sky(dir);
    if (g.params.w > 0.0) {
        let frag = v.pos.xy;
        let cell = vec2<f32>(floor(frag.x / 2.0 + frag.y * 0.15), floor((frag.y + g.misc.x * 9.0) / 11.0));
        c = mix(c, vec3<f32>(0.75, 0.78, 0.82), step(1.0 - g.params.w * 0.35, hash2(cell)) * 0.35);
    }
    o.color = vec4<f32>(c, 1.0);
    o.seg_class = 0u;
    return o;
}

// ---- ground: one quad textured with the town's surface map ----

struct GroundVs {
    @builtin(position) pos: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn vs_ground(@location(0) p: vec3<f32>) -> GroundVs {
    var o: GroundVs;
    o.pos = g.view_proj * vec4<f32>(p, 1.0);
    o.world = p;
    return o;
}

@fragment
fn fs_ground(v: GroundVs) -> Out {
    let uv = (v.world.xy - g.ground.xy) * g.ground.zw;
    let size = vec2<f32>(g.misc.y, g.misc.z);
    let texel = vec2<i32>(clamp(vec2<f32>(uv.x, 1.0 - uv.y) * size, vec2<f32>(0.0), size - 1.0));
    let seg_class = textureLoad(class_tex, texel, 0).r;
    var albedo = textureLoad(albedo_tex, texel, 0).rgb;
    let n = vec3<f32>(0.0, 0.0, 1.0);
    var c = light(albedo, n);
    // Dry weathers skip the wet shading (it would add nothing): on a
    // software rasteriser this per-pixel work is most of a frame.
    if ((seg_class == 3u || seg_class == 2u) && (g.params.y > 0.0 || g.params.z > 0.0)) {
        // Wet surfaces darken and mirror the sky; puddles lie in patches.
        let wet = g.params.y;
        let puddle = smoothstep(0.55, 0.7, noise(v.world.xy * 0.15) * 0.7 + noise(v.world.xy * 0.6) * 0.3) * g.params.z;
        let view = normalize(v.world - g.eye.xyz);
        let refl = sky(reflect(view, n));
        let shine = clamp(wet * 0.35 + puddle * 0.8, 0.0, 0.9);
        c = mix(c * (1.0 - wet * 0.45), refl * 0.8, shine * (0.4 + 0.6 * pow(1.0 - abs(view.z), 3.0)));
    }
    var o: Out;
    o.color = vec4<f32>(finish(c, v.world, v.pos.xy), 1.0);
    o.seg_class = seg_class;
    return o;
}

// ---- boxes: every building, tree, pole, light, vehicle and pedestrian ----

struct BoxVs {
    @builtin(position) pos: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
    @location(3) @interpolate(flat) seg_class: u32,
    @location(4) local: vec3<f32>,
    @location(5) half: vec3<f32>,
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
    let w = vec3<f32>(centre.x + c * l.x - s * l.y, centre.y + s * l.x + c * l.y, centre.z + l.z);
    var o: BoxVs;
    o.pos = g.view_proj * vec4<f32>(w, 1.0);
    o.world = w;
    o.normal = vec3<f32>(c * normal.x - s * normal.y, s * normal.x + c * normal.y, normal.z);
    o.color = color;
    o.seg_class = u32(half.w);
    o.local = l;
    o.half = half.xyz;
    return o;
}

@fragment
fn fs_box(v: BoxVs) -> Out {
    var albedo = v.color.rgb;
    let material = v.color.a;
    var emissive = vec3<f32>(0.0);
    if (material > 0.5 && material < 1.5 && abs(v.normal.z) < 0.5) {
        // Facades: rows of windows, one storey (3.1 m) apart.
        let along = select(v.local.y + v.half.y, v.local.x + v.half.x, abs(v.normal.x) < 0.5);
        let up = v.local.z + v.half.z;
        let wx = fract(along / 2.6);
        let wz = fract(up / 3.1);
        if (wx > 0.25 && wx < 0.8 && wz > 0.35 && wz < 0.8 && up > 1.0) {
            albedo = vec3<f32>(0.22, 0.28, 0.36) + 0.1 * hash2(floor(vec2<f32>(along / 2.6, up / 3.1)));
        }
    }
    if (material > 1.5) {
        emissive = v.color.rgb * 0.9;
    }
    let c = light(albedo, normalize(v.normal)) + emissive;
    var o: Out;
    o.color = vec4<f32>(finish(c, v.world, v.pos.xy), 1.0);
    o.seg_class = v.seg_class;
    return o;
}
