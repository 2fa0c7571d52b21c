//! A small software renderer: analytic primitives ray-cast inside their projected screen
//! rectangle into a z-buffer (colour, depth along the optical axis, surface id, incidence).
//! Written by hand: the scenes are a few dozen spheres, capsules, cylinders and boxes, for which
//! exact ray intersection is simpler and faster than tessellating for a triangle rasteriser.

use std::cell::RefCell;

use socialteach_types::Intrinsics;

use crate::geom::{v3, Rot, V3};

/// What a pixel's surface belongs to (for masks and ground truth).
pub type SurfaceId = u16;
/// The surface id of the wall and floor.
pub const ID_BACKGROUND: SurfaceId = 0;

/// Surface appearance.
#[derive(Clone, Copy, Debug)]
pub struct Material {
    /// Base colour, linear RGB.
    pub colour: [f32; 3],
    /// Its pattern.
    pub pattern: Pattern,
    /// What it belongs to.
    pub id: SurfaceId,
}

/// How a surface's colour varies.
#[derive(Clone, Copy, Debug)]
pub enum Pattern {
    /// One colour.
    Plain,
    /// Stripes along a local axis with a second colour and a period in metres.
    Stripes {
        /// The second colour.
        other: [f32; 3],
        /// Stripe width, metres.
        period: f64,
    },
    /// A checkerboard in local coordinates.
    Checker {
        /// The second colour.
        other: [f32; 3],
        /// Square side, metres.
        period: f64,
    },
}

/// A primitive's geometry, metres.
#[derive(Clone, Copy, Debug)]
pub enum Shape {
    /// A sphere.
    Sphere {
        /// Centre.
        c: V3,
        /// Radius.
        r: f64,
    },
    /// Segment `a`-`b` with radius `r` and hemispherical ends.
    Capsule {
        /// One end.
        a: V3,
        /// The other end.
        b: V3,
        /// Radius.
        r: f64,
    },
    /// Flat-ended cylinder from `a` to `b`.
    Cylinder {
        /// One end.
        a: V3,
        /// The other end.
        b: V3,
        /// Radius.
        r: f64,
    },
    /// Oriented box: centre, rotation, half-extents along its local axes.
    Box {
        /// Centre.
        c: V3,
        /// Orientation.
        rot: Rot,
        /// Half-extents.
        half: V3,
    },
}

/// A shape with a material.
#[derive(Clone, Copy, Debug)]
pub struct Primitive {
    /// Its geometry.
    pub shape: Shape,
    /// Its appearance.
    pub material: Material,
}

impl Primitive {
    /// The primitive in the frame of a camera at the origin turned by `cam` (camera to world):
    /// what the renderer, which always looks along +z, needs when the camera has moved.
    pub fn to_camera(&self, cam: &Rot) -> Primitive {
        let f = |v: V3| cam.apply_inv(v);
        let shape = match self.shape {
            Shape::Sphere { c, r } => Shape::Sphere { c: f(c), r },
            Shape::Capsule { a, b, r } => Shape::Capsule {
                a: f(a),
                b: f(b),
                r,
            },
            Shape::Cylinder { a, b, r } => Shape::Cylinder {
                a: f(a),
                b: f(b),
                r,
            },
            Shape::Box { c, rot, half } => Shape::Box {
                c: f(c),
                rot: Rot {
                    cols: rot.cols.map(f),
                },
                half,
            },
        };
        Primitive {
            shape,
            material: self.material,
        }
    }
}

/// Ray hit: distance along the (unit) ray, normal, local coordinates for the pattern.
struct Hit {
    t: f64,
    n: V3,
    local: V3,
}

fn hit_sphere(o: V3, d: V3, c: V3, r: f64) -> Option<Hit> {
    let oc = o - c;
    let b = oc.dot(d);
    let q = oc.dot(oc) - r * r;
    let disc = b * b - q;
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    if t <= 1e-6 {
        return None;
    }
    let p = o + d * t;
    Some(Hit {
        t,
        n: (p - c) * (1.0 / r),
        local: p - c,
    })
}

fn hit_cylinder(o: V3, d: V3, a: V3, b: V3, r: f64, capsule: bool) -> Option<Hit> {
    let axis = b - a;
    let len = axis.norm();
    if len < 1e-9 {
        return hit_sphere(o, d, a, r);
    }
    let u = axis * (1.0 / len);
    let oa = o - a;
    let dd = d - u * d.dot(u);
    let oo = oa - u * oa.dot(u);
    let qa = dd.dot(dd);
    let qb = 2.0 * dd.dot(oo);
    let qc = oo.dot(oo) - r * r;
    let mut best: Option<Hit> = None;
    let mut consider = |h: Hit| {
        if h.t > 1e-6 && best.as_ref().is_none_or(|b| h.t < b.t) {
            best = Some(h);
        }
    };
    if qa > 1e-12 {
        let disc = qb * qb - 4.0 * qa * qc;
        // A ray that misses the infinite cylinder misses the end caps and spheres too (they lie
        // inside it): most rays of the screen rectangle of a slanted limb.
        if disc < 0.0 {
            return None;
        }
        {
            let t = (-qb - disc.sqrt()) / (2.0 * qa);
            let p = o + d * t;
            let s = (p - a).dot(u);
            if (0.0..=len).contains(&s) {
                let n = ((p - a) - u * s).normalized();
                consider(Hit {
                    t,
                    n,
                    local: v3(s, (p - a).dot(n), 0.0),
                });
            }
        }
    }
    if capsule {
        for c in [a, b] {
            if let Some(h) = hit_sphere(o, d, c, r) {
                consider(h);
            }
        }
    } else {
        for (c, n) in [(a, -u), (b, u)] {
            let den = d.dot(n);
            if den.abs() > 1e-12 {
                let t = (c - o).dot(n) / den;
                let p = o + d * t;
                if (p - c).norm() <= r {
                    consider(Hit { t, n, local: p - c });
                }
            }
        }
    }
    best
}

fn hit_box(o: V3, d: V3, c: V3, rot: &Rot, half: V3) -> Option<Hit> {
    box_hit_local(rot.apply_inv(o - c), rot.apply_inv(d), rot, half)
}

/// [`hit_box`] with the ray's origin `lo` and direction `ld` in the box's frame.
#[inline]
fn box_hit_local(lo: V3, ld: V3, rot: &Rot, half: V3) -> Option<Hit> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut axis = 0;
    let mut sign = 1.0;
    let h = [half.x, half.y, half.z];
    let p = [lo.x, lo.y, lo.z];
    let q = [ld.x, ld.y, ld.z];
    for k in 0..3 {
        if q[k].abs() < 1e-12 {
            if p[k].abs() > h[k] {
                return None;
            }
            continue;
        }
        let mut ta = (-h[k] - p[k]) / q[k];
        let mut tb = (h[k] - p[k]) / q[k];
        let mut s = -1.0;
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
            s = 1.0;
        }
        if ta > t0 {
            t0 = ta;
            axis = k;
            sign = s;
        }
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    if t0 <= 1e-6 {
        return None;
    }
    let mut ln = [0.0; 3];
    ln[axis] = sign;
    let local = lo + ld * t0;
    Some(Hit {
        t: t0,
        n: rot.apply(v3(ln[0], ln[1], ln[2])),
        local,
    })
}

impl Primitive {
    fn intersect(&self, o: V3, d: V3) -> Option<Hit> {
        match self.shape {
            Shape::Sphere { c, r } => hit_sphere(o, d, c, r),
            Shape::Capsule { a, b, r } => hit_cylinder(o, d, a, b, r, true),
            Shape::Cylinder { a, b, r } => hit_cylinder(o, d, a, b, r, false),
            Shape::Box { c, ref rot, half } => hit_box(o, d, c, rot, half),
        }
    }

    /// A lower bound of the primitive's depth (z) anywhere.
    fn near_z(&self) -> f64 {
        match self.shape {
            Shape::Sphere { c, r } => c.z - r,
            Shape::Capsule { a, b, r } | Shape::Cylinder { a, b, r } => a.z.min(b.z) - r,
            Shape::Box { c, half, .. } => c.z - half.norm(),
        }
    }

    /// Conservative pixel rectangle `[x0, x1) x [y0, y1)`, or `None` if behind the camera.
    fn screen_rect(&self, k: &Intrinsics) -> Option<(f64, f64, f64, f64)> {
        let sphere = |c: V3, r: f64| -> Option<(f64, f64, f64, f64)> {
            let zn = c.z - r;
            if zn <= 0.05 {
                return None;
            }
            let (mut x0, mut x1, mut y0, mut y1) = (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            );
            for z in [zn, c.z + r] {
                for (dx, dy) in [(-r, -r), (r, r)] {
                    let u = k.fx * (c.x + dx) / z + k.cx;
                    let v = k.fy * (c.y + dy) / z + k.cy;
                    x0 = x0.min(u);
                    x1 = x1.max(u);
                    y0 = y0.min(v);
                    y1 = y1.max(v);
                }
            }
            Some((x0, x1, y0, y1))
        };
        let union = |a: Option<(f64, f64, f64, f64)>, b: Option<(f64, f64, f64, f64)>| match (a, b)
        {
            (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1), a.2.min(b.2), a.3.max(b.3))),
            _ => None,
        };
        match self.shape {
            Shape::Sphere { c, r } => sphere(c, r),
            // The convex hull of the two end spheres holds the capsule and the cylinder.
            Shape::Capsule { a, b, r } | Shape::Cylinder { a, b, r } => {
                union(sphere(a, r), sphere(b, r))
            }
            Shape::Box { c, ref rot, half } => {
                let mut acc: Option<(f64, f64, f64, f64)> = None;
                for sx in [-1.0, 1.0] {
                    for sy in [-1.0, 1.0] {
                        for sz in [-1.0, 1.0] {
                            let p = c + rot.apply(v3(sx * half.x, sy * half.y, sz * half.z));
                            let r = sphere(p, 1e-6);
                            acc = match acc {
                                None => r,
                                some => union(some, r),
                            };
                            acc?;
                        }
                    }
                }
                acc
            }
        }
    }
}

/// A primitive made ready for the rays of one frame, which all start at the camera centre:
/// what does not depend on the ray is computed once, with the same arithmetic as
/// [`Primitive::intersect`] (the same pixels, bit for bit; a test holds them to it).
enum Prepared {
    Sphere(SphereAt),
    Cylinder {
        a: V3,
        r: f64,
        capsule: bool,
        u: V3,
        len: f64,
        oo: V3,
        qc: f64,
        ends: [SphereAt; 2],
    },
    Box {
        rot: Rot,
        half: V3,
        lo: V3,
    },
}

/// A sphere and its ray-independent terms for rays from the origin.
#[derive(Clone, Copy)]
struct SphereAt {
    c: V3,
    r: f64,
    oc: V3,
    q: f64,
}

impl SphereAt {
    fn new(c: V3, r: f64) -> Self {
        let oc = V3::default() - c;
        Self {
            c,
            r,
            oc,
            q: oc.dot(oc) - r * r,
        }
    }

    /// [`hit_sphere`] from the origin.
    #[inline]
    fn hit(&self, d: V3) -> Option<Hit> {
        let b = self.oc.dot(d);
        let disc = b * b - self.q;
        if disc < 0.0 {
            return None;
        }
        let t = -b - disc.sqrt();
        if t <= 1e-6 {
            return None;
        }
        let p = V3::default() + d * t;
        Some(Hit {
            t,
            n: (p - self.c) * (1.0 / self.r),
            local: p - self.c,
        })
    }
}

/// How far from an end of its axis a cylinder's side hit must be for the ends to be skipped:
/// the ends lie inside the infinite cylinder, so where the ray enters it on the side, strictly
/// between the ends, nothing of the ends is nearer (they can only tie at the rims).
const SIDE_MARGIN: f64 = 1e-6;

impl Prepared {
    fn of(p: &Primitive) -> Self {
        match p.shape {
            Shape::Sphere { c, r } => Prepared::Sphere(SphereAt::new(c, r)),
            Shape::Capsule { a, b, r } | Shape::Cylinder { a, b, r } => {
                let capsule = matches!(p.shape, Shape::Capsule { .. });
                let axis = b - a;
                let len = axis.norm();
                if len < 1e-9 {
                    return Prepared::Sphere(SphereAt::new(a, r));
                }
                let u = axis * (1.0 / len);
                let oa = V3::default() - a;
                let oo = oa - u * oa.dot(u);
                Prepared::Cylinder {
                    a,
                    r,
                    capsule,
                    u,
                    len,
                    oo,
                    qc: oo.dot(oo) - r * r,
                    ends: [SphereAt::new(a, r), SphereAt::new(b, r)],
                }
            }
            Shape::Box { c, rot, half } => Prepared::Box {
                rot,
                half,
                lo: rot.apply_inv(V3::default() - c),
            },
        }
    }

    /// [`Primitive::intersect`] for the ray `d` from the origin.
    #[inline]
    fn intersect(&self, d: V3) -> Option<Hit> {
        match self {
            Prepared::Sphere(s) => s.hit(d),
            Prepared::Box { rot, half, lo } => box_hit_local(*lo, rot.apply_inv(d), rot, *half),
            &Prepared::Cylinder {
                a,
                r,
                capsule,
                u,
                len,
                oo,
                qc,
                ref ends,
            } => {
                let dd = d - u * d.dot(u);
                let qa = dd.dot(dd);
                let qb = 2.0 * dd.dot(oo);
                let mut best: Option<Hit> = None;
                let mut consider = |h: Hit| {
                    if h.t > 1e-6 && best.as_ref().is_none_or(|b| h.t < b.t) {
                        best = Some(h);
                    }
                };
                let mut side_inside = false;
                if qa > 1e-12 {
                    let disc = qb * qb - 4.0 * qa * qc;
                    if disc < 0.0 {
                        return None;
                    }
                    let t = (-qb - disc.sqrt()) / (2.0 * qa);
                    let p = V3::default() + d * t;
                    let s = (p - a).dot(u);
                    if (0.0..=len).contains(&s) {
                        let n = ((p - a) - u * s).normalized();
                        side_inside = t > 1e-6 && s > SIDE_MARGIN && s < len - SIDE_MARGIN;
                        consider(Hit {
                            t,
                            n,
                            local: v3(s, (p - a).dot(n), 0.0),
                        });
                    }
                }
                if side_inside {
                    return best;
                }
                if capsule {
                    for e in ends {
                        if let Some(h) = e.hit(d) {
                            consider(h);
                        }
                    }
                } else {
                    for (c, n) in [(ends[0].c, -u), (ends[1].c, u)] {
                        let den = d.dot(n);
                        if den.abs() > 1e-12 {
                            let t = (c - V3::default()).dot(n) / den;
                            let p = V3::default() + d * t;
                            if (p - c).norm() <= r {
                                consider(Hit { t, n, local: p - c });
                            }
                        }
                    }
                }
                best
            }
        }
    }
}

/// `x.floor() as i64` without the library call (`floor` is one instruction only from SSE4.1
/// on, which the portable build does not assume): the texture lookups call it per pixel.
#[inline]
fn floor_i(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x {
        t - 1
    } else {
        t
    }
}

/// Render targets.
#[derive(Debug)]
pub struct Buffers {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Linear RGB in [0, 1].
    pub colour: Vec<[f32; 3]>,
    /// Depth along the optical axis, metres; `f32::INFINITY` where nothing was hit.
    pub depth: Vec<f32>,
    /// Surface id per pixel.
    pub id: Vec<SurfaceId>,
    /// |cos| of the angle between the view ray and the surface normal.
    pub incidence: Vec<f32>,
}

/// Scene lighting and background.
#[derive(Clone, Copy, Debug)]
pub struct Environment {
    /// Depth of the back wall, metres.
    pub wall_z: f64,
    /// Its colour.
    pub wall_colour: [f32; 3],
    /// Height of the floor (y), metres.
    pub floor_y: f64,
    /// Its colour.
    pub floor_colour: [f32; 3],
    /// Direction the light travels (unit).
    pub light: V3,
    /// Ambient light.
    pub ambient: f32,
    /// Scale of the direct light.
    pub brightness: f32,
}

/// Renders the background and `prims`.
pub fn render(k: &Intrinsics, env: &Environment, prims: &[Primitive]) -> Buffers {
    render_over(k, env, &background(k, env), prims)
}

impl Environment {
    /// The environment for primitives given in the frame of a camera turned by `cam`: the
    /// light direction in that frame (the wall and floor stay in the world: see
    /// [`background_from`]).
    pub fn seen_from(&self, cam: &Rot) -> Environment {
        Environment {
            light: cam.apply_inv(self.light),
            ..*self
        }
    }
}

/// The wall and floor alone (the same for every frame of a session).
pub fn background(k: &Intrinsics, env: &Environment) -> Buffers {
    background_from(k, env, &Rot::IDENTITY)
}

/// The wall and floor seen by a camera at the origin turned by `cam` (camera to world).
pub fn background_from(k: &Intrinsics, env: &Environment, cam: &Rot) -> Buffers {
    let mut b = Buffers::empty();
    background_into(k, env, cam, &mut b);
    b
}

impl Buffers {
    /// No pixels (a canvas to render into).
    pub fn empty() -> Buffers {
        Buffers {
            width: 0,
            height: 0,
            colour: Vec::new(),
            depth: Vec::new(),
            id: Vec::new(),
            incidence: Vec::new(),
        }
    }

    /// Makes this a copy of `o`, reusing the memory it has.
    pub fn copy_from(&mut self, o: &Buffers) {
        self.width = o.width;
        self.height = o.height;
        self.colour.clone_from(&o.colour);
        self.depth.clone_from(&o.depth);
        self.id.clone_from(&o.id);
        self.incidence.clone_from(&o.incidence);
    }
}

/// [`background_from`] into `b` (every pixel written, its memory reused).
pub fn background_into(k: &Intrinsics, env: &Environment, cam: &Rot, b: &mut Buffers) {
    let n = (k.width * k.height) as usize;
    b.width = k.width;
    b.height = k.height;
    b.colour.resize(n, [0.0; 3]);
    b.depth.resize(n, f32::INFINITY);
    b.id.resize(n, ID_BACKGROUND);
    b.incidence.resize(n, 1.0);
    with_rays(k, |rays| background_rays(k, env, cam, b, rays));
}

/// [`background_into`] with the pixels' unit rays.
fn background_rays(k: &Intrinsics, env: &Environment, cam: &Rot, b: &mut Buffers, rays: &[V3]) {
    let turned = *cam != Rot::IDENTITY;
    let (w, h) = (k.width, k.height);
    let shade = |n: V3, base: [f32; 3]| {
        let lambert = (-(n.dot(env.light))).max(0.0) as f32;
        let s = (env.ambient + (1.0 - env.ambient) * lambert) * env.brightness;
        [base[0] * s, base[1] * s, base[2] * s]
    };
    let floor = (
        v3(0.0, -1.0, 0.0),
        shade(v3(0.0, -1.0, 0.0), env.floor_colour),
    );
    let wall = (
        v3(0.0, 0.0, -1.0),
        shade(v3(0.0, 0.0, -1.0), env.wall_colour),
    );
    // Background: wall and floor planes, analytically per pixel; each plane's shade is the
    // same everywhere. The pixel grid's ray coordinates, a column's and a row's once.
    let xs: Vec<f64> = (0..w).map(|x| (f64::from(x) + 0.5 - k.cx) / k.fx).collect();
    for y in 0..h {
        let yn = (f64::from(y) + 0.5 - k.cy) / k.fy;
        for (x, &xn) in (0..w).zip(&xs) {
            let d_cam = v3(xn, yn, 1.0);
            // The same ray in the world; its parameter t is also the depth along the camera's
            // optical axis (d_cam.z = 1).
            let d = if turned { cam.apply(d_cam) } else { d_cam };
            let i = (y * w + x) as usize;
            let t_wall = if d.z > 1e-9 {
                env.wall_z / d.z
            } else {
                f64::INFINITY
            };
            let t_floor = if d.y > 1e-9 {
                env.floor_y / d.y
            } else {
                f64::INFINITY
            };
            let (z, normal, c, tex) = if t_floor < t_wall {
                let p = d * t_floor;
                let chk = (floor_i(p.x * 2.0) + floor_i(p.z * 2.0)) % 2 == 0;
                (t_floor, floor.0, floor.1, if chk { 1.0 } else { 0.85 })
            } else {
                let p = d * t_wall;
                let band = floor_i(p.y * 3.0).rem_euclid(2) == 0;
                (t_wall, wall.0, wall.1, if band { 1.0 } else { 0.93 })
            };
            if !z.is_finite() {
                b.colour[i] = [0.0; 3];
                b.depth[i] = f32::INFINITY;
                b.id[i] = ID_BACKGROUND;
                b.incidence[i] = 1.0;
                continue;
            }
            b.colour[i] = [c[0] * tex, c[1] * tex, c[2] * tex];
            b.depth[i] = z as f32;
            b.id[i] = ID_BACKGROUND;
            // |cos| between the unit ray and the plane's normal: a turn keeps the ray's length,
            // so its inverse is the pixel's (the ray table's z), not a square root per pixel.
            b.incidence[i] = (d.dot(normal) * rays[i].z).abs() as f32;
        }
    }
}

/// Unit view rays through every pixel's centre, row-major. They are the same for every frame
/// of a camera, so they are computed once per thread and camera, not per pixel and primitive.
fn with_rays<T>(k: &Intrinsics, f: impl FnOnce(&[V3]) -> T) -> T {
    thread_local! {
        static RAYS: RefCell<Option<(Intrinsics, Vec<V3>)>> = const { RefCell::new(None) };
    }
    RAYS.with(|cell| {
        let mut c = cell.borrow_mut();
        if !matches!(&*c, Some((kk, _)) if kk == k) {
            let mut v = Vec::with_capacity((k.width * k.height) as usize);
            for y in 0..k.height {
                for x in 0..k.width {
                    v.push(pixel_ray(k, x, y));
                }
            }
            *c = Some((*k, v));
        }
        f(c.as_ref().map_or(&[][..], |c| &c.1[..]))
    })
}

fn pixel_ray(k: &Intrinsics, x: u32, y: u32) -> V3 {
    v3(
        (f64::from(x) + 0.5 - k.cx) / k.fx,
        (f64::from(y) + 0.5 - k.cy) / k.fy,
        1.0,
    )
    .normalized()
}

/// A capsule's or cylinder's axis projected to pixels, and a radius around it beyond which no
/// pixel sees the shape: most of the screen rectangle of a slanted limb, skipped without a ray.
///
/// A point `X = S + e` of the shape (`S` on the axis, `|e| <= r`) projects within
/// `f r (S.z + |S_xy|) / (S.z (S.z - r))` pixels of `S`'s projection (the difference of the two
/// projections, bounded term by term), and the axis projects to the segment between its ends'
/// projections; over the axis that is at most `f r (1 + m / z) / (z - r)` with `z` the nearer
/// end's depth and `m` the larger of the ends' distances from the optical axis.
struct AxisBound {
    a: (f64, f64),
    ab: (f64, f64),
    len2: f64,
    r2: f64,
}

impl AxisBound {
    fn of(k: &Intrinsics, a: V3, b: V3, r: f64) -> Option<Self> {
        let z = a.z.min(b.z);
        if z - r <= 0.05 {
            return None;
        }
        let m = a.x.hypot(a.y).max(b.x.hypot(b.y));
        // One pixel more for the rounding of the projections.
        let rad = k.fx.max(k.fy) * r * (1.0 + m / z) / (z - r) + 1.0;
        let p = |v: V3| (k.fx * v.x / v.z + k.cx, k.fy * v.y / v.z + k.cy);
        let (pa, pb) = (p(a), p(b));
        let ab = (pb.0 - pa.0, pb.1 - pa.1);
        Some(Self {
            a: pa,
            ab,
            len2: ab.0 * ab.0 + ab.1 * ab.1,
            r2: rad * rad,
        })
    }

    /// The pixel centres `u` of the row at `v` that can be within the bound: the row's chord
    /// of the bound (two discs and the band between them, a convex set), a pixel wider on
    /// each side; `None` where the row misses it. [`outside`](Self::outside) still decides
    /// each pixel of the chord.
    fn row_span(&self, v: f64) -> Option<(f64, f64)> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let b = (self.a.0 + self.ab.0, self.a.1 + self.ab.1);
        for c in [self.a, b] {
            let dy = v - c.1;
            if dy * dy <= self.r2 {
                let w = (self.r2 - dy * dy).sqrt();
                lo = lo.min(c.0 - w);
                hi = hi.max(c.0 + w);
            }
        }
        if self.len2 > 0.0 && self.ab.1 != 0.0 {
            let s = (self.r2 / self.len2).sqrt();
            let n = (-self.ab.1 * s, self.ab.0 * s);
            for sign in [-1.0, 1.0] {
                let p = (self.a.0 + sign * n.0, self.a.1 + sign * n.1);
                let t = (v - p.1) / self.ab.1;
                if (0.0..=1.0).contains(&t) {
                    let u = p.0 + t * self.ab.0;
                    lo = lo.min(u);
                    hi = hi.max(u);
                }
            }
        }
        (lo <= hi).then_some((lo - 1.0, hi + 1.0))
    }

    /// Whether the pixel centre `(u, v)` is beyond the bound.
    #[inline]
    fn outside(&self, u: f64, v: f64) -> bool {
        let (dx, dy) = (u - self.a.0, v - self.a.1);
        let t = if self.len2 > 0.0 {
            ((dx * self.ab.0 + dy * self.ab.1) / self.len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (ex, ey) = (dx - t * self.ab.0, dy - t * self.ab.1);
        ex * ex + ey * ey > self.r2
    }
}

/// Renders `prims` over a copy of `background`.
pub fn render_over(
    k: &Intrinsics,
    env: &Environment,
    background: &Buffers,
    prims: &[Primitive],
) -> Buffers {
    let mut b = Buffers {
        width: background.width,
        height: background.height,
        colour: background.colour.clone(),
        depth: background.depth.clone(),
        id: background.id.clone(),
        incidence: background.incidence.clone(),
    };
    render_into(k, env, &mut b, prims);
    b
}

/// Renders `prims` over what `b` holds (a background): [`render_over`] without the copy.
pub fn render_into(k: &Intrinsics, env: &Environment, b: &mut Buffers, prims: &[Primitive]) {
    with_rays(k, |rays| draw(k, env, b, prims, Some(rays)));
}

/// Draws `prims` into `b`; with `rays`, the pixels' rays from the table, the primitives
/// prepared for rays from the origin ([`Prepared`]) and the axis bound of capsules and
/// cylinders row by row; without them every ray computed and tested with
/// [`Primitive::intersect`] (what the table, the preparation and the bound must not change).
fn draw(
    k: &Intrinsics,
    env: &Environment,
    b: &mut Buffers,
    prims: &[Primitive],
    rays: Option<&[V3]>,
) {
    let (w, h) = (k.width, k.height);
    let shade = |n: V3, base: [f32; 3]| {
        let lambert = (-(n.dot(env.light))).max(0.0) as f32;
        let s = (env.ambient + (1.0 - env.ambient) * lambert) * env.brightness;
        [base[0] * s, base[1] * s, base[2] * s]
    };
    // Front to back, so that pixels already covered by something nearer skip the ray test.
    let mut order: Vec<(f64, &Primitive)> = prims.iter().map(|p| (p.near_z(), p)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (near, p) in order {
        let near = near as f32;
        let Some((x0, x1, y0, y1)) = p.screen_rect(k) else {
            continue;
        };
        let xa = x0.floor().max(0.0) as u32;
        let xb = x1.ceil().clamp(0.0, f64::from(w)) as u32;
        let ya = y0.floor().max(0.0) as u32;
        let yb = y1.ceil().clamp(0.0, f64::from(h)) as u32;
        let bound = match (rays, p.shape) {
            (Some(_), Shape::Capsule { a, b, r } | Shape::Cylinder { a, b, r }) => {
                AxisBound::of(k, a, b, r)
            }
            _ => None,
        };
        let prepared = rays.map(|_| Prepared::of(p));
        for y in ya..yb {
            let (mut xs, mut xe) = (xa, xb);
            if let Some(s) = &bound {
                let Some((lo, hi)) = s.row_span(f64::from(y) + 0.5) else {
                    continue;
                };
                // Pixel centres x + 0.5 in [lo, hi].
                xs = xs.max((lo - 0.5).floor().max(0.0) as u32);
                xe = xe.min((hi - 0.5).ceil().max(0.0) as u32 + 1);
            }
            for x in xs..xe {
                let i = (y * w + x) as usize;
                if b.depth[i] <= near {
                    continue;
                }
                if bound
                    .as_ref()
                    .is_some_and(|s| s.outside(f64::from(x) + 0.5, f64::from(y) + 0.5))
                {
                    continue;
                }
                let (dn, hit) = match (rays, &prepared) {
                    (Some(r), Some(q)) => (r[i], q.intersect(r[i])),
                    _ => {
                        let dn = pixel_ray(k, x, y);
                        (dn, p.intersect(V3::default(), dn))
                    }
                };
                let Some(hit) = hit else {
                    continue;
                };
                let z = hit.t * dn.z;
                if (z as f32) < b.depth[i] {
                    let base = match p.material.pattern {
                        Pattern::Plain => p.material.colour,
                        Pattern::Stripes { other, period } => {
                            if floor_i(hit.local.x / period).rem_euclid(2) == 0 {
                                p.material.colour
                            } else {
                                other
                            }
                        }
                        Pattern::Checker { other, period } => {
                            let s = floor_i(hit.local.x / period)
                                + floor_i(hit.local.y / period)
                                + floor_i(hit.local.z / period);
                            if s.rem_euclid(2) == 0 {
                                p.material.colour
                            } else {
                                other
                            }
                        }
                    };
                    b.colour[i] = shade(hit.n, base);
                    b.depth[i] = z as f32;
                    b.id[i] = p.material.id;
                    b.incidence[i] = dn.dot(hit.n).abs() as f32;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env() -> Environment {
        Environment {
            wall_z: 4.0,
            wall_colour: [0.8, 0.8, 0.8],
            floor_y: 1.1,
            floor_colour: [0.5, 0.4, 0.3],
            light: v3(0.0, 0.6, 0.8).normalized(),
            ambient: 0.4,
            brightness: 1.0,
        }
    }

    #[test]
    fn sphere_depth_and_id() {
        let k = Intrinsics::default();
        let m = Material {
            colour: [1.0, 0.0, 0.0],
            pattern: Pattern::Plain,
            id: 7,
        };
        let prims = [Primitive {
            shape: Shape::Sphere {
                c: v3(0.0, 0.0, 2.0),
                r: 0.1,
            },
            material: m,
        }];
        let b = render(&k, &env(), &prims);
        let centre = (240 * 640 + 320) as usize;
        assert_eq!(b.id[centre], 7);
        assert!((b.depth[centre] - 1.9).abs() < 1e-3, "{}", b.depth[centre]);
        // Radius 0.1 m at 2 m spans about 617 * 0.1 / 2 = 31 px either side.
        assert_eq!(b.id[(240 * 640 + 320 + 25) as usize], 7);
        assert_eq!(b.id[(240 * 640 + 320 + 36) as usize], ID_BACKGROUND);
        // Background: the wall at 4 m at the image centre, the floor below.
        assert_eq!(b.depth[(10 * 640 + 10) as usize], 4.0);
        assert!(b.depth[(479 * 640 + 320) as usize] < 4.0);
    }

    #[test]
    fn box_and_cylinder_faces() {
        let k = Intrinsics::default();
        let m = Material {
            colour: [0.0, 1.0, 0.0],
            pattern: Pattern::Plain,
            id: 3,
        };
        let prims = [
            Primitive {
                shape: Shape::Box {
                    c: v3(-0.3, 0.0, 1.5),
                    rot: Rot::IDENTITY,
                    half: v3(0.05, 0.05, 0.05),
                },
                material: m,
            },
            Primitive {
                shape: Shape::Cylinder {
                    a: v3(0.3, -0.1, 1.5),
                    b: v3(0.3, 0.1, 1.5),
                    r: 0.04,
                },
                material: m,
            },
        ];
        let b = render(&k, &env(), &prims);
        let (u, v) = ((-0.3 / 1.45 * 617.0 + 320.0) as u32, 240u32);
        assert!((b.depth[(v * 640 + u) as usize] - 1.45).abs() < 1e-3);
        let (u, v) = ((0.3 / 1.46 * 617.0 + 320.0) as u32, 240u32);
        assert!(
            (b.depth[(v * 640 + u) as usize] - 1.46).abs() < 2e-3,
            "{}",
            b.depth[(v * 640 + u) as usize]
        );
    }

    #[test]
    fn the_ray_table_preparation_and_axis_bound_change_no_pixel() {
        use rand::{Rng, SeedableRng};
        let k = Intrinsics::default();
        let mut rng = rand::rngs::SmallRng::seed_from_u64(5);
        let bg = background(&k, &env());
        for round in 0..6 {
            // Slanted limbs near and far, off the optical axis and across the image edges, some
            // crossing each other, as the people and objects of the scenes are; balls and
            // turned boxes among them.
            let prims: Vec<Primitive> = (0..40)
                .map(|i| {
                    let z = rng.random_range(0.35..3.5);
                    let a = v3(
                        rng.random_range(-1.2..1.2) * z,
                        rng.random_range(-0.9..0.9) * z,
                        z,
                    );
                    let b = a + v3(
                        rng.random_range(-0.4..0.4),
                        rng.random_range(-0.4..0.4),
                        rng.random_range(-0.3..0.3),
                    );
                    let r = rng.random_range(0.01..0.09);
                    let rot = Rot::yaw_pitch_roll(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-1.5..1.5),
                        rng.random_range(-3.0..3.0),
                    );
                    let half = v3(r, 2.0 * r, 0.5 * r + 0.01);
                    Primitive {
                        shape: match i % 4 {
                            0 => Shape::Capsule { a, b, r },
                            1 => Shape::Cylinder { a, b, r },
                            2 => Shape::Sphere { c: a, r },
                            _ => Shape::Box { c: a, rot, half },
                        },
                        material: Material {
                            colour: [0.2, 0.5, 0.7],
                            pattern: Pattern::Stripes {
                                other: [0.9, 0.1, 0.1],
                                period: 0.03,
                            },
                            id: 10 + i,
                        },
                    }
                })
                .collect();
            let fast = render_over(&k, &env(), &bg, &prims);
            let mut slow = render_over(&k, &env(), &bg, &[]);
            draw(&k, &env(), &mut slow, &prims, None);
            let bits = |b: &Buffers| -> Vec<u32> {
                b.colour
                    .iter()
                    .flat_map(|c| c.iter().map(|v| v.to_bits()))
                    .chain(b.depth.iter().map(|v| v.to_bits()))
                    .chain(b.incidence.iter().map(|v| v.to_bits()))
                    .chain(b.id.iter().map(|&v| u32::from(v)))
                    .collect()
            };
            assert!(bits(&fast) == bits(&slow), "round {round}: pixels differ");
            let drawn = fast.id.iter().filter(|&&v| v != ID_BACKGROUND).count();
            assert!(drawn > 5_000, "round {round}: only {drawn} pixels drawn");
        }
    }
}
