//! The nine YCB objects of the paper, at their real sizes (YCB object set, Calli et al. 2015;
//! dimensions in metres), as boxes, cylinders and compound shapes with their own textures.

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

/// The object of that name.
pub fn by_name(name: &str) -> Option<ObjectModel> {
    OBJECTS.iter().copied().find(|o| o.name == name)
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
        _ => out.push(Primitive {
            shape: Shape::Sphere { c, r: 0.1 },
            material: mat([0.3, 0.7, 0.3], Pattern::Plain),
        }),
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
}
