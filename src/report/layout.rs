//! Text layout for the plots: estimated text boxes, a coarse map of where the data lies,
//! and a greedy placer that puts each label where its box meets no other label, stays
//! inside the plotting area and covers as little data as it can.
//!
//! A text of `n` characters at SVG font size `s` is taken to be `0.6 s n` wide and `s`
//! high (the estimate `tests/it/plots.rs` reads the SVGs with). plotters' SVG backend writes
//! a font of size `f` as `font-size = f / 1.24`.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::KersError;

/// SVG font size (pixels) of a plotters font size.
pub fn font_px(size: f64) -> f64 {
    size / 1.24
}

/// Estimated (width, height) in pixels of `text` at plotters font size `size`.
pub fn text_size(text: &str, size: f64) -> (f64, f64) {
    let s = font_px(size);
    (0.6 * s * text.chars().count() as f64, s)
}

/// The largest plotters font size, at most `size`, at which `text` is estimated to fit
/// into `width` pixels.
pub fn fit_font(text: &str, size: f64, width: f64) -> f64 {
    let (w, _) = text_size(text, size);
    if w <= width {
        size
    } else {
        (size * width / w).floor().max(8.0)
    }
}

/// An axis-aligned box in pixels (y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bx {
    /// Left edge, pixels.
    pub x0: f64,
    /// Top edge, pixels.
    pub y0: f64,
    /// Right edge, pixels.
    pub x1: f64,
    /// Bottom edge, pixels.
    pub y1: f64,
}

impl Bx {
    /// The box with top left corner (`x0`, `y0`), width `w` and height `h`.
    pub fn new(x0: f64, y0: f64, w: f64, h: f64) -> Bx {
        Bx {
            x0,
            y0,
            x1: x0 + w,
            y1: y0 + h,
        }
    }
    /// The box of width `w` and height `h` centred on (`cx`, `cy`).
    pub fn centred(cx: f64, cy: f64, w: f64, h: f64) -> Bx {
        Bx::new(cx - w / 2.0, cy - h / 2.0, w, h)
    }
    /// The box widened by `d` pixels on every side.
    pub fn grow(self, d: f64) -> Bx {
        Bx {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }
    /// Whether the two boxes share interior (touching edges do not count).
    pub fn overlaps(&self, o: &Bx) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    /// Whether this box lies inside `o` (edges may touch).
    pub fn within(&self, o: &Bx) -> bool {
        self.x0 >= o.x0 && self.y0 >= o.y0 && self.x1 <= o.x1 && self.y1 <= o.y1
    }
    /// Width, pixels.
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }
    /// Height, pixels.
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }
    /// The point of the box nearest to `p`.
    pub fn nearest(&self, p: (f64, f64)) -> (f64, f64) {
        (p.0.clamp(self.x0, self.x1), p.1.clamp(self.y0, self.y1))
    }
    /// Whether the segment a–b passes through the box (sampled every pixel).
    pub fn hit_by(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        let n = ((b.0 - a.0).hypot(b.1 - a.1)).ceil().clamp(1.0, 4000.0) as usize;
        (0..=n).any(|k| {
            let t = k as f64 / n as f64;
            let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            x > self.x0 && x < self.x1 && y > self.y0 && y < self.y1
        })
    }
    fn corner(&self) -> (i32, i32) {
        (self.x0.round() as i32, self.y0.round() as i32)
    }
    fn corners(&self) -> [(i32, i32); 2] {
        [
            self.corner(),
            (self.x1.round() as i32, self.y1.round() as i32),
        ]
    }
}

/// Side of a cell of the occupancy map, pixels.
const CELL: f64 = 4.0;

/// Where the data lies: a grid of 4-pixel cells over the canvas, each holding the
/// heaviest thing drawn through it (a line 1, a marker more).
#[derive(Debug, Clone)]
pub struct Occupancy {
    cols: usize,
    rows: usize,
    cells: Vec<u8>,
}

impl Occupancy {
    /// An empty map of a `width` × `height` pixel canvas.
    pub fn new(width: u32, height: u32) -> Occupancy {
        let cols = (width as f64 / CELL).ceil() as usize;
        let rows = (height as f64 / CELL).ceil() as usize;
        Occupancy {
            cols,
            rows,
            cells: vec![0; cols * rows],
        }
    }
    /// Marks the cell under `p` with `weight` (a cell keeps its heaviest); a point off
    /// the canvas is ignored.
    pub fn point(&mut self, p: (f64, f64), weight: u8) {
        if !(p.0.is_finite() && p.1.is_finite()) || p.0 < 0.0 || p.1 < 0.0 {
            return;
        }
        let (c, r) = ((p.0 / CELL) as usize, (p.1 / CELL) as usize);
        if c < self.cols && r < self.rows {
            let v = &mut self.cells[r * self.cols + c];
            *v = (*v).max(weight);
        }
    }
    /// A line from a to b (sampled every 2 pixels).
    pub fn segment(&mut self, a: (f64, f64), b: (f64, f64), weight: u8) {
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        if !len.is_finite() {
            return;
        }
        let n = (len / 2.0).ceil().clamp(1.0, 2000.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            self.point((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)), weight);
        }
    }
    /// Everything within `r` pixels of `c` (a marker).
    pub fn disc(&mut self, c: (f64, f64), r: f64, weight: u8) {
        let mut y = c.1 - r;
        while y <= c.1 + r {
            let mut x = c.0 - r;
            while x <= c.0 + r {
                self.point((x, y), weight);
                x += CELL / 2.0;
            }
            y += CELL / 2.0;
        }
    }
    /// The weight of the data under a box.
    pub fn cost(&self, b: &Bx) -> u32 {
        let c0 = (b.x0.max(0.0) / CELL) as usize;
        let r0 = (b.y0.max(0.0) / CELL) as usize;
        let c1 = ((b.x1.max(0.0) / CELL).ceil() as usize).min(self.cols);
        let r1 = ((b.y1.max(0.0) / CELL).ceil() as usize).min(self.rows);
        let mut s = 0u32;
        for r in r0..r1 {
            for c in c0..c1 {
                s += self.cells[r * self.cols + c] as u32;
            }
        }
        s
    }
}

/// Space kept between two labels, pixels.
const GAP: f64 = 2.0;
/// Distances from its point at which a label is tried, pixels.
const RADII: [f64; 14] = [
    5.0, 12.0, 20.0, 30.0, 42.0, 56.0, 72.0, 90.0, 110.0, 135.0, 165.0, 200.0, 240.0, 290.0,
];
/// Beyond this distance a label is tied to its point by a leader line.
pub const LEADER: f64 = 10.0;

/// The greedy placer: labels are placed one at a time, each where it meets no label
/// placed before it, inside the area, covering the least data.
#[derive(Debug, Clone)]
pub struct Placer {
    /// The plotting area every label must stay inside.
    pub area: Bx,
    /// The boxes of the labels placed so far.
    pub taken: Vec<Bx>,
    /// Where the data lies.
    pub occ: Occupancy,
}

impl Placer {
    /// A placer with no label placed yet.
    pub fn new(area: Bx, occ: Occupancy) -> Placer {
        Placer {
            area,
            taken: Vec::new(),
            occ,
        }
    }
    /// Inside the area and clear of every label placed.
    pub fn fits(&self, b: &Bx) -> bool {
        b.within(&self.area) && !self.taken.iter().any(|t| t.overlaps(&b.grow(GAP)))
    }
    /// Marks `b` as taken (a legend placed by other means): later labels keep clear of
    /// it.
    pub fn take(&mut self, b: Bx) {
        self.taken.push(b);
    }
    /// A box of `size` near `anchor`: the free one of least distance plus covered data,
    /// whose leader line crosses no other label if there is one such. Returns the box
    /// and whether it needs a leader line back to the anchor.
    pub fn near(&mut self, anchor: (f64, f64), size: (f64, f64)) -> Option<(Bx, bool)> {
        let (b, r) = self
            .nearest_free(anchor, size, true)
            .or_else(|| self.nearest_free(anchor, size, false))?;
        self.take(b);
        Some((b, r > LEADER))
    }
    fn nearest_free(
        &self,
        anchor: (f64, f64),
        size: (f64, f64),
        clear_leader: bool,
    ) -> Option<(Bx, f64)> {
        let (w, h) = size;
        let mut best: Option<(f64, Bx, f64)> = None;
        for &r in &RADII {
            if best.is_some_and(|b| b.0 <= r) {
                break;
            }
            for k in 0..16 {
                let a = k as f64 * std::f64::consts::PI / 8.0;
                let (c, s) = (a.cos(), a.sin());
                let b = Bx::centred(
                    anchor.0 + c * (r + w / 2.0),
                    anchor.1 + s * (r + h / 2.0),
                    w,
                    h,
                );
                if !self.fits(&b) {
                    continue;
                }
                if clear_leader
                    && r > LEADER
                    && self
                        .taken
                        .iter()
                        .any(|t| t.hit_by(anchor, b.nearest(anchor)))
                {
                    continue;
                }
                // Right of the point reads best, then above, then the rest.
                let side = if c > 0.3 {
                    0.0
                } else if s < -0.3 {
                    2.0
                } else {
                    4.0
                };
                let cost = r + side + 3.0 * self.occ.cost(&b) as f64;
                if best.is_none_or(|x| cost < x.0) {
                    best = Some((cost, b, r));
                }
            }
        }
        best.map(|(_, b, r)| (b, r))
    }
    /// The best free box among `candidates` (each with its own extra cost), taken.
    pub fn best_of(&mut self, candidates: impl IntoIterator<Item = (Bx, f64)>) -> Option<Bx> {
        let mut best: Option<(f64, Bx)> = None;
        for (b, extra) in candidates {
            if !self.fits(&b) {
                continue;
            }
            let cost = extra + 3.0 * self.occ.cost(&b) as f64;
            if best.is_none_or(|x| cost < x.0) {
                best = Some((cost, b));
            }
        }
        let (_, b) = best?;
        self.take(b);
        Some(b)
    }
    /// A label beside the vertical line at pixel `x`: from the top down, right of the
    /// line first, never across one of the `others` (so that it reads as this line's).
    pub fn beside_vline(&mut self, x: f64, size: (f64, f64), others: &[f64]) -> Option<Bx> {
        let (w, h) = size;
        let area = self.area;
        let mut c = Vec::new();
        let mut k = 0;
        loop {
            let y = area.y0 + 3.0 + k as f64 * (h + GAP + 1.0);
            if y + h > area.y1 {
                break;
            }
            c.push((Bx::new(x + 4.0, y, w, h), k as f64 * 2.0));
            c.push((Bx::new(x - 4.0 - w, y, w, h), k as f64 * 2.0 + 3.0));
            k += 1;
        }
        let crossed = |b: &Bx| others.iter().any(|o| *o >= b.x0 - GAP && *o <= b.x1 + GAP);
        self.best_of(c.into_iter().filter(|(b, _)| !crossed(b)))
    }
    /// A label on the horizontal line at pixel `y`: just above or below it, from the left.
    pub fn on_hline(&mut self, y: f64, size: (f64, f64)) -> Option<Bx> {
        let (w, h) = size;
        let area = self.area;
        let mut c = Vec::new();
        let mut x = area.x0 + 4.0;
        let mut k = 0.0;
        while x + w <= area.x1 {
            c.push((Bx::new(x, y - 2.0 - h, w, h), k));
            c.push((Bx::new(x, y + 2.0, w, h), k + 2.0));
            x += 24.0;
            k += 1.0;
        }
        self.best_of(c)
    }
}

/// Draws `text` with its top left corner at the box's, on a white ground.
pub fn label<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    b: &Bx,
    text: &str,
    size: f64,
    color: &RGBColor,
    ground: bool,
) -> Result<(), KersError> {
    if ground {
        root.draw(&Rectangle::new(
            b.grow(1.5).corners(),
            WHITE.mix(0.85).filled(),
        ))
        .map_err(err)?;
    }
    root.draw(&Text::new(
        text.to_string(),
        b.corner(),
        ("sans-serif", size)
            .into_font()
            .color(color)
            .pos(Pos::new(HPos::Left, VPos::Top)),
    ))
    .map_err(err)
}

/// A thin grey line from a point to the label it belongs to.
pub fn leader<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    from: (f64, f64),
    to: &Bx,
) -> Result<(), KersError> {
    let p = to.nearest(from);
    root.draw(&PathElement::new(
        vec![
            (from.0.round() as i32, from.1.round() as i32),
            (p.0.round() as i32, p.1.round() as i32),
        ],
        BLACK.mix(0.45).stroke_width(1),
    ))
    .map_err(err)
}

/// A plotting error as a [`KersError::Output`] of "a plot".
pub(crate) fn err<E: std::fmt::Display>(e: E) -> KersError {
    KersError::output("a plot", e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piled_labels_fan_out_without_overlap() {
        let area = Bx::new(0.0, 0.0, 600.0, 400.0);
        let mut p = Placer::new(area, Occupancy::new(600, 400));
        let size = text_size("const:10000 +0.0 %", 12.0);
        let mut boxes = Vec::new();
        for _ in 0..8 {
            boxes.push(p.near((300.0, 200.0), size).expect("placed").0);
        }
        for (i, a) in boxes.iter().enumerate() {
            assert!(a.within(&area));
            for b in &boxes[i + 1..] {
                assert!(!a.overlaps(b), "{a:?} {b:?}");
            }
        }
    }

    #[test]
    fn a_label_at_the_edge_stays_inside() {
        let area = Bx::new(0.0, 0.0, 600.0, 400.0);
        let mut p = Placer::new(area, Occupancy::new(600, 400));
        let (b, _) = p
            .near((598.0, 200.0), text_size("const:2500 +11.0 %", 12.0))
            .unwrap();
        assert!(b.within(&area) && b.x1 < 598.0);
    }

    #[test]
    fn labels_avoid_data() {
        let area = Bx::new(0.0, 0.0, 600.0, 400.0);
        let mut occ = Occupancy::new(600, 400);
        // A horizontal line right of the point: the label goes elsewhere.
        occ.segment((300.0, 200.0), (600.0, 200.0), 1);
        let mut p = Placer::new(area, occ);
        let (b, _) = p.near((300.0, 200.0), (60.0, 10.0)).unwrap();
        assert!(!(b.y0 < 200.0 && b.y1 > 200.0 && b.x1 > 300.0), "{b:?}");
    }
}
