//! The nine YCB objects of the paper, at their real sizes (YCB object set, Calli et al. 2015;
//! dimensions in metres), as boxes, cylinders and compound shapes with their own textures; and
//! procedural objects beside them (`proc-000` ...), whose shape, size, colours and texture are
//! drawn from their number, so that a teaching session can hold many objects.

use crate::geom::{v3, Rot, V3};
use crate::render::{Material, Pattern, Primitive, Shape, SurfaceId};

/// Size class used by the scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Size {
    /// Small objects (mug, banana, ...).
    Small,
    /// Medium objects.
    Medium,
    /// Big objects (boxes, the bleach bottle).
    Big,
}

/// A YCB object the simulator can show.
#[derive(Clone, Copy, Debug)]
pub struct ObjectModel {
    /// Its YCB name (`025_mug`).
    pub name: &'static str,
    /// Its size class in Tables II-IV.
    pub size: Size,
}

/// The nine objects of the experiment.
pub const OBJECTS: [ObjectModel; 9] = [
    ObjectModel {
        name: "025_mug",
        size: Size::Small,
    },
    ObjectModel {
        name: "011_banana",
        size: Size::Small,
    },
    ObjectModel {
        name: "010_potted_meat_can",
        size: Size::Small,
    },
    ObjectModel {
        name: "004_sugar_box",
        size: Size::Medium,
    },
    ObjectModel {
        name: "006_mustard_bottle",
        size: Size::Medium,
    },
    ObjectModel {
        name: "037_scissors",
        size: Size::Medium,
    },
    ObjectModel {
        name: "003_cracker_box",
        size: Size::Big,
    },
    ObjectModel {
        name: "021_bleach_cleanser",
        size: Size::Big,
    },
    ObjectModel {
        name: "035_power_drill",
        size: Size::Big,
    },
];

/// How many procedural objects there are (`proc-000` to `proc-199`).
pub const PROCEDURAL: usize = 200;

/// The procedural objects' names, made once.
fn procedural_names() -> &'static [String] {
    static NAMES: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    NAMES.get_or_init(|| (0..PROCEDURAL).map(|i| format!("proc-{i:03}")).collect())
}

/// The object of that name: a YCB one or a procedural one (`proc-NNN`).
pub fn by_name(name: &str) -> Option<ObjectModel> {
    OBJECTS
        .iter()
        .copied()
        .find(|o| o.name == name)
        .or_else(|| {
            let i = procedural_index(name)?;
            Some(ObjectModel {
                name: procedural_names()[i].as_str(),
                size: Procedural::of(i).size,
            })
        })
}

/// The first `n` procedural objects (at most [`PROCEDURAL`]).
pub fn procedural(n: usize) -> Vec<ObjectModel> {
    (0..n.min(PROCEDURAL))
        .filter_map(|i| by_name(&procedural_names()[i]))
        .collect()
}

fn procedural_index(name: &str) -> Option<usize> {
    let i: usize = name.strip_prefix("proc-")?.parse().ok()?;
    (i < PROCEDURAL && name.len() == 8).then_some(i)
}

/// A procedural object's shape: one of four kinds, its size (the longest side between 6 and
/// 30 cm), two colours and a texture, all drawn from its number.
#[derive(Clone, Copy, Debug)]
struct Procedural {
    kind: u32,
    /// Half-extents (box), or radius and half-length (cylinder, capsule: x and y).
    half: V3,
    colour: [f32; 3],
    other: [f32; 3],
    pattern: u32,
    period: f64,
    size: Size,
}

impl Procedural {
    fn of(i: usize) -> Self {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::SmallRng::seed_from_u64(
            0x7072_6f63 ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        );
        let kind = rng.random_range(0..4u32);
        let long = rng.random_range(0.06..0.30f64);
        let a = long * rng.random_range(0.3..0.9f64);
        let b = long * rng.random_range(0.2..0.8f64);
        let half = match kind {
            // A box, a long box standing up, a cylinder, a capsule.
            0 => v3(a / 2.0, long / 2.0, b / 2.0),
            1 => v3(b / 2.0, long / 2.0, b / 2.0),
            _ => v3(a.min(long * 0.6) / 2.0, long / 2.0, 0.0),
        };
        let hsv = |h: f64, s: f64, v: f64| -> [f32; 3] {
            let c = v * s;
            let hp = (h * 6.0) % 6.0;
            let x = c * (1.0 - ((hp % 2.0) - 1.0).abs());
            let (r, g, b) = match hp as u32 {
                0 => (c, x, 0.0),
                1 => (x, c, 0.0),
                2 => (0.0, c, x),
                3 => (0.0, x, c),
                4 => (x, 0.0, c),
                _ => (c, 0.0, x),
            };
            let m = v - c;
            [(r + m) as f32, (g + m) as f32, (b + m) as f32]
        };
        let h = rng.random_range(0.0..1.0f64);
        let colour = hsv(h, rng.random_range(0.4..1.0), rng.random_range(0.35..0.95));
        let other = hsv(
            (h + rng.random_range(0.25..0.75)) % 1.0,
            rng.random_range(0.2..1.0),
            rng.random_range(0.3..1.0),
        );
        let size = if long < 0.12 {
            Size::Small
        } else if long < 0.2 {
            Size::Medium
        } else {
            Size::Big
        };
        Self {
            kind,
            half,
            colour,
            other,
            pattern: rng.random_range(0..3u32),
            period: long * rng.random_range(0.08..0.3),
            size,
        }
    }
}

/// The object's primitives, centred at `c` with orientation `rot` (local y = the object's
/// long axis, pointing down when upright).
pub fn primitives(name: &str, c: V3, rot: &Rot, id: SurfaceId, out: &mut Vec<Primitive>) {
    let at = |p: V3| c + rot.apply(p);
    let mat = |colour, pattern| Material {
        colour,
        pattern,
        id,
    };
    let bx = |cc: V3, half: V3, m: Material| Primitive {
        shape: Shape::Box {
            c: at(cc),
            rot: *rot,
            half,
        },
        material: m,
    };
    let cyl = |a: V3, b: V3, r: f64, m: Material| Primitive {
        shape: Shape::Cylinder {
            a: at(a),
            b: at(b),
            r,
        },
        material: m,
    };
    let cap = |a: V3, b: V3, r: f64, m: Material| Primitive {
        shape: Shape::Capsule {
            a: at(a),
            b: at(b),
            r,
        },
        material: m,
    };
    match name {
        "025_mug" => {
            out.push(cyl(
                v3(0.0, -0.04, 0.0),
                v3(0.0, 0.04, 0.0),
                0.04,
                mat(
                    [0.75, 0.1, 0.1],
                    Pattern::Stripes {
                        other: [0.9, 0.85, 0.8],
                        period: 0.02,
                    },
                ),
            ));
            out.push(cap(
                v3(0.045, -0.025, 0.0),
                v3(0.045, 0.025, 0.0),
                0.012,
                mat([0.7, 0.1, 0.1], Pattern::Plain),
            ));
        }
        "011_banana" => {
            let y = [0.95, 0.8, 0.15];
            let pts = [
                v3(-0.09, 0.03, 0.0),
                v3(-0.04, -0.005, 0.0),
                v3(0.02, -0.015, 0.0),
                v3(0.08, 0.01, 0.0),
            ];
            for w in pts.windows(2) {
                out.push(cap(
                    w[0],
                    w[1],
                    0.018,
                    mat(
                        y,
                        Pattern::Stripes {
                            other: [0.85, 0.7, 0.12],
                            period: 0.03,
                        },
                    ),
                ));
            }
            out.push(cap(
                v3(0.08, 0.01, 0.0),
                v3(0.1, 0.03, 0.0),
                0.006,
                mat([0.35, 0.25, 0.1], Pattern::Plain),
            ));
        }
        "010_potted_meat_can" => {
            out.push(bx(
                v3(0.0, 0.0, 0.0),
                v3(0.051, 0.0415, 0.0285),
                mat(
                    [0.15, 0.3, 0.75],
                    Pattern::Stripes {
                        other: [0.95, 0.85, 0.2],
                        period: 0.025,
                    },
                ),
            ));
        }
        "004_sugar_box" => {
            out.push(bx(
                v3(0.0, 0.0, 0.0),
                v3(0.0445, 0.0875, 0.0195),
                mat(
                    [0.95, 0.9, 0.3],
                    Pattern::Checker {
                        other: [0.95, 0.95, 0.95],
                        period: 0.03,
                    },
                ),
            ));
        }
        "006_mustard_bottle" => {
            out.push(cyl(
                v3(0.0, -0.07, 0.0),
                v3(0.0, 0.09, 0.0),
                0.035,
                mat(
                    [0.95, 0.8, 0.05],
                    Pattern::Stripes {
                        other: [0.2, 0.3, 0.8],
                        period: 0.05,
                    },
                ),
            ));
            out.push(cyl(
                v3(0.0, -0.1, 0.0),
                v3(0.0, -0.07, 0.0),
                0.012,
                mat([0.9, 0.75, 0.05], Pattern::Plain),
            ));
        }
        "037_scissors" => {
            let steel = mat([0.7, 0.72, 0.75], Pattern::Plain);
            out.push(bx(v3(-0.008, -0.045, 0.0), v3(0.006, 0.055, 0.003), steel));
            out.push(bx(v3(0.008, -0.045, 0.0), v3(0.006, 0.055, 0.003), steel));
            let red = mat([0.85, 0.1, 0.15], Pattern::Plain);
            out.push(cap(
                v3(-0.025, 0.03, 0.0),
                v3(-0.025, 0.07, 0.0),
                0.014,
                red,
            ));
            out.push(cap(v3(0.025, 0.03, 0.0), v3(0.025, 0.07, 0.0), 0.014, red));
        }
        "003_cracker_box" => {
            out.push(bx(
                v3(0.0, 0.0, 0.0),
                v3(0.08, 0.1065, 0.0305),
                mat(
                    [0.8, 0.15, 0.1],
                    Pattern::Checker {
                        other: [0.95, 0.9, 0.8],
                        period: 0.05,
                    },
                ),
            ));
        }
        "021_bleach_cleanser" => {
            out.push(bx(
                v3(0.0, 0.02, 0.0),
                v3(0.05, 0.105, 0.033),
                mat(
                    [0.92, 0.92, 0.95],
                    Pattern::Stripes {
                        other: [0.2, 0.35, 0.85],
                        period: 0.04,
                    },
                ),
            ));
            out.push(cyl(
                v3(0.0, -0.12, 0.0),
                v3(0.0, -0.085, 0.0),
                0.016,
                mat([0.2, 0.35, 0.85], Pattern::Plain),
            ));
        }
        "035_power_drill" => {
            let teal = mat(
                [0.1, 0.55, 0.55],
                Pattern::Stripes {
                    other: [0.1, 0.1, 0.1],
                    period: 0.04,
                },
            );
            out.push(bx(v3(0.02, -0.06, 0.0), v3(0.09, 0.03, 0.03), teal));
            out.push(bx(
                v3(-0.02, 0.02, 0.0),
                v3(0.025, 0.06, 0.025),
                mat([0.12, 0.12, 0.12], Pattern::Plain),
            ));
            out.push(bx(v3(-0.02, 0.1, 0.0), v3(0.04, 0.02, 0.035), teal));
            out.push(cyl(
                v3(0.11, -0.06, 0.0),
                v3(0.15, -0.06, 0.0),
                0.006,
                mat([0.6, 0.6, 0.6], Pattern::Plain),
            ));
        }
        // Distractor props: a plain crate and a ball.
        "crate" => out.push(bx(
            v3(0.0, 0.0, 0.0),
            v3(0.15, 0.12, 0.12),
            mat(
                [0.55, 0.4, 0.25],
                Pattern::Stripes {
                    other: [0.45, 0.32, 0.2],
                    period: 0.04,
                },
            ),
        )),
        _ => match procedural_index(name) {
            Some(i) => {
                let p = Procedural::of(i);
                let pattern = match p.pattern {
                    0 => Pattern::Plain,
                    1 => Pattern::Stripes {
                        other: p.other,
                        period: p.period,
                    },
                    _ => Pattern::Checker {
                        other: p.other,
                        period: p.period,
                    },
                };
                let m = mat(p.colour, pattern);
                let (top, bottom) = (v3(0.0, -p.half.y, 0.0), v3(0.0, p.half.y, 0.0));
                out.push(match p.kind {
                    0 | 1 => bx(v3(0.0, 0.0, 0.0), p.half, m),
                    2 => cyl(top, bottom, p.half.x, m),
                    _ => cap(
                        v3(0.0, -(p.half.y - p.half.x).max(0.0), 0.0),
                        v3(0.0, (p.half.y - p.half.x).max(0.0), 0.0),
                        p.half.x,
                        m,
                    ),
                });
            }
            None => out.push(Primitive {
                shape: Shape::Sphere { c, r: 0.1 },
                material: mat([0.3, 0.7, 0.3], Pattern::Plain),
            }),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_object_has_geometry_of_its_size() {
        for o in OBJECTS {
            let mut p = Vec::new();
            primitives(o.name, v3(0.0, 0.0, 1.0), &Rot::IDENTITY, 5, &mut p);
            assert!(!p.is_empty(), "{}", o.name);
        }
        assert_eq!(by_name("035_power_drill").map(|o| o.size), Some(Size::Big));
        assert!(by_name("nope").is_none());
    }

    #[test]
    fn procedural_objects_are_named_drawn_from_their_number_and_differ() {
        let objs = procedural(100);
        assert_eq!(objs.len(), 100);
        assert_eq!(objs[7].name, "proc-007");
        assert_eq!(by_name("proc-007").map(|o| o.name), Some("proc-007"));
        for bad in ["proc-200", "proc-7", "proc-0077", "proc-abc"] {
            assert!(by_name(bad).is_none(), "{bad}");
        }
        assert_eq!(procedural(1000).len(), PROCEDURAL);
        // All three size classes, and shapes of several kinds and colours.
        for z in [Size::Small, Size::Medium, Size::Big] {
            let n = objs.iter().filter(|o| o.size == z).count();
            assert!(n >= 15, "{z:?}: {n}");
        }
        let shape = |name: &str| {
            let mut p = Vec::new();
            primitives(name, v3(0.0, 0.0, 1.0), &Rot::IDENTITY, 5, &mut p);
            assert_eq!(p.len(), 1, "{name}");
            format!("{:?}", p[0])
        };
        // The same number gives the same object; different numbers different ones.
        assert_eq!(shape("proc-042"), shape("proc-042"));
        let distinct: std::collections::BTreeSet<String> =
            objs.iter().map(|o| shape(o.name)).collect();
        assert_eq!(distinct.len(), 100);
        let kinds = |k: &str| objs.iter().filter(|o| shape(o.name).contains(k)).count();
        assert!(kinds("Box") >= 20 && kinds("Cylinder") >= 10 && kinds("Capsule") >= 10);
        assert!(kinds("Checker") >= 10 && kinds("Stripes") >= 10 && kinds("Plain") >= 10);
    }
}
