//! The look of a series, shared by every plot: the palette, the stroke patterns, the
//! marker shapes, and the style table that gives each kind of series ([`Role`]) its
//! colour, dash, marker and weight, so that the optimum, a baseline or a tuned
//! controller looks the same in every figure.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::KersError;
use crate::report::layout::err;

/// Palette shared by every plot, so that one series keeps its colour across figures:
/// the ten of matplotlib's tab10 with indigo for its grey (grey means "no value" in the
/// heatmaps), then six darker ones (black first).
const PALETTE: [RGBColor; 16] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(75, 0, 130),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 0),
    RGBColor(0, 0, 139),
    RGBColor(139, 0, 90),
    RGBColor(0, 110, 110),
    RGBColor(128, 110, 0),
    RGBColor(250, 128, 114),
];

/// How many distinct colours [`color`] gives.
pub const PALETTE_LEN: usize = PALETTE.len();

/// The palette index of black, kept for the optimum.
pub const BLACK_INDEX: usize = 10;

/// The palette's colour `i` (cyclic).
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The stroke pattern of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dash {
    /// An unbroken line.
    #[default]
    Solid,
    /// Dashes of 8 pixels, gaps of 5.
    Dashed,
    /// Dashes of 16 pixels, gaps of 5.
    LongDash,
    /// Dashes of 4 pixels, gaps of 3.
    ShortDash,
    /// Dots of 2 pixels, gaps of 3.
    Dotted,
}

impl Dash {
    /// Every pattern, solid first.
    pub const ALL: [Dash; 5] = [
        Dash::Solid,
        Dash::Dashed,
        Dash::LongDash,
        Dash::ShortDash,
        Dash::Dotted,
    ];
    /// (dash, gap) in pixels; None: solid.
    pub fn pattern(self) -> Option<(u32, u32)> {
        match self {
            Dash::Solid => None,
            Dash::Dashed => Some((8, 5)),
            Dash::LongDash => Some((16, 5)),
            Dash::ShortDash => Some((4, 3)),
            Dash::Dotted => Some((2, 3)),
        }
    }
}

/// The outline of a marker.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Shape {
    /// A disc or ring.
    #[default]
    Circle,
    /// A square on its side.
    Square,
    /// A triangle, point up.
    Triangle,
    /// A square on its corner.
    Diamond,
    /// A triangle, point down.
    InvTriangle,
    /// A plus sign with broad arms.
    Plus,
}

impl Shape {
    /// Every shape, in the order the style table hands them out.
    pub const ALL: [Shape; 6] = [
        Shape::Circle,
        Shape::Square,
        Shape::Triangle,
        Shape::Diamond,
        Shape::InvTriangle,
        Shape::Plus,
    ];
}

/// A marker: its shape, filled or drawn as an outline. An outline is drawn larger and
/// after the filled markers, so that one on top of a filled marker leaves both visible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Mark {
    /// The outline.
    pub shape: Shape,
    /// Drawn as an outline (larger) rather than filled.
    pub hollow: bool,
}

/// Radius of a filled marker, pixels.
const FILLED_R: f64 = 4.5;
/// Radius of an outline marker, pixels (it rings a filled marker at the same place).
const HOLLOW_R: f64 = 6.0;

impl Mark {
    /// A filled marker of this shape.
    pub fn filled(shape: Shape) -> Mark {
        Mark {
            shape,
            hollow: false,
        }
    }
    /// An outline marker of this shape.
    pub fn hollow(shape: Shape) -> Mark {
        Mark {
            shape,
            hollow: true,
        }
    }
    /// The radius the marker reaches, pixels.
    pub fn radius(self) -> f64 {
        if self.hollow {
            HOLLOW_R
        } else {
            FILLED_R
        }
    }
    /// The corners of the shape centred on `c` (empty for a circle).
    fn corners(self, c: (f64, f64)) -> Vec<(i32, i32)> {
        let r = self.radius();
        let at = |pts: &[(f64, f64)]| -> Vec<(i32, i32)> {
            pts.iter()
                .map(|p| {
                    (
                        (c.0 + p.0 * r).round() as i32,
                        (c.1 + p.1 * r).round() as i32,
                    )
                })
                .collect()
        };
        let (s, h) = (0.85, 0.866 * 1.15);
        match self.shape {
            Shape::Circle => Vec::new(),
            Shape::Square => at(&[(-s, -s), (s, -s), (s, s), (-s, s)]),
            Shape::Triangle => at(&[(0.0, -1.15), (h, 0.575), (-h, 0.575)]),
            Shape::InvTriangle => at(&[(0.0, 1.15), (h, -0.575), (-h, -0.575)]),
            Shape::Diamond => at(&[(0.0, -1.15), (1.15, 0.0), (0.0, 1.15), (-1.15, 0.0)]),
            Shape::Plus => {
                let (a, b) = (0.38, 1.05);
                at(&[
                    (-a, -b),
                    (a, -b),
                    (a, -a),
                    (b, -a),
                    (b, a),
                    (a, a),
                    (a, b),
                    (-a, b),
                    (-a, a),
                    (-b, a),
                    (-b, -a),
                    (-a, -a),
                ])
            }
        }
    }
    /// Draws the marker centred on pixel `c`.
    pub fn draw<DB: DrawingBackend>(
        self,
        root: &DrawingArea<DB, Shift>,
        c: (f64, f64),
        colour: RGBColor,
    ) -> Result<(), KersError> {
        let centre = (c.0.round() as i32, c.1.round() as i32);
        let r = self.radius().round() as u32;
        let fill = ShapeStyle::from(&colour).filled();
        let line = ShapeStyle::from(&colour).stroke_width(2);
        let corners = self.corners(c);
        match (corners.is_empty(), self.hollow) {
            (true, false) => root.draw(&Circle::new(centre, r, fill)),
            (true, true) => root.draw(&Circle::new(centre, r, line)),
            (false, false) => root.draw(&Polygon::new(corners, fill)),
            (false, true) => {
                let mut closed = corners;
                closed.push(closed[0]);
                root.draw(&PathElement::new(closed, line))
            }
        }
        .map_err(err)
    }
}

/// What a series stands for; its look follows from it in every plot (see [`look`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The optimum (or the clairvoyant optimum): black, thickest, drawn over the lines.
    Optimum,
    /// The `k`-th fixed baseline controller (p:50, const:5000, ...): dashed, outline
    /// markers.
    Baseline(usize),
    /// The `k`-th tuned controller: solid, filled markers, in the darker colours no
    /// baseline has.
    Tuned(usize),
    /// The `k`-th of a set of controllers of equal standing (closed-loop): solid and
    /// filled for even `k`, dashed and outlined for odd `k`.
    Peer(usize),
}

/// The look of a series: colour, stroke, marker and weight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Look {
    /// Index into the palette ([`color`]).
    pub color: usize,
    /// The stroke pattern of its line.
    pub dash: Dash,
    /// The marker at its points (a series of points, a sparse line) and, where `along`,
    /// along its line.
    pub mark: Option<Mark>,
    /// Markers spaced along the line, offset from those of the other series, so that
    /// curves lying on one another all stay visible.
    pub along: bool,
    /// Drawn thickest and over every other line.
    pub bold: bool,
}

/// The style table: the look of each role.
pub fn look(role: Role) -> Look {
    const BASELINE_DASHES: [Dash; 4] =
        [Dash::Dashed, Dash::ShortDash, Dash::LongDash, Dash::Dotted];
    // The palette without black, for peers.
    let peer_colour = |k: usize| {
        let c = k % (PALETTE_LEN - 1);
        if c >= BLACK_INDEX {
            c + 1
        } else {
            c
        }
    };
    let shape = |k: usize| Shape::ALL[k % Shape::ALL.len()];
    match role {
        Role::Optimum => Look {
            color: BLACK_INDEX,
            dash: Dash::Solid,
            mark: Some(Mark::hollow(Shape::Circle)),
            along: false,
            bold: true,
        },
        Role::Baseline(k) => Look {
            color: k % BLACK_INDEX,
            dash: BASELINE_DASHES[(k / BLACK_INDEX) % BASELINE_DASHES.len()],
            mark: Some(Mark::hollow(shape(k))),
            along: true,
            bold: false,
        },
        Role::Tuned(k) => Look {
            color: BLACK_INDEX + 1 + k % (PALETTE_LEN - BLACK_INDEX - 1),
            dash: Dash::Solid,
            mark: Some(Mark::filled(shape(k + 1))),
            along: true,
            bold: false,
        },
        Role::Peer(k) => Look {
            color: peer_colour(k),
            dash: if k % 2 == 0 {
                Dash::Solid
            } else {
                Dash::Dashed
            },
            mark: Some(Mark {
                shape: shape(k / 2 + k % 2),
                hollow: k % 2 == 1,
            }),
            along: true,
            bold: false,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_roles_of_a_kind_all_look_different() {
        // Ten of a kind differ in look, the first five in colour too.
        for make in [Role::Baseline, Role::Tuned, Role::Peer] {
            let looks: Vec<Look> = (0..10).map(|k| look(make(k))).collect();
            for (i, a) in looks.iter().enumerate() {
                for (j, b) in looks.iter().enumerate().skip(i + 1) {
                    assert_ne!(a, b);
                    if j < 5 {
                        assert_ne!(a.color, b.color, "{a:?} {b:?}");
                    }
                }
                assert_ne!(a.color, BLACK_INDEX, "black is the optimum's");
            }
        }
        // Neighbouring peers differ in stroke and in marker, not only in colour.
        let (a, b) = (look(Role::Peer(1)), look(Role::Peer(2)));
        assert_ne!(a.dash, b.dash);
        assert_ne!(a.mark, b.mark);
    }
}
