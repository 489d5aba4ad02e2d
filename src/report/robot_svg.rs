//! `tandem robot show --svg`: an arm at one configuration in two orthographic views
//! (front: x-z, side: y-z), each link's collision-mesh outline (the convex hull of its
//! projected vertices) under its collision spheres (circles: an orthographic view of a
//! sphere is a circle of the same radius). Plain SVG text.

use std::fmt::Write as _;

use nalgebra::Point3;

use crate::kinematics::collision::CollisionModel;
use crate::kinematics::ArmState;

/// Pixels per metre and the margin around each view (m).
const SCALE: f64 = 400.0;
const MARGIN: f64 = 0.1;

/// Renders the two views; `state` is the arm's forward kinematics at the configuration
/// (frames and sphere centres), `radii` the spheres' radii in the robot's point order.
pub fn robot_views(model: &CollisionModel, state: &ArmState, radii: &[f64], title: &str) -> String {
    // World-frame vertices of each link.
    let links: Vec<Vec<Point3<f64>>> = model
        .links
        .iter()
        .map(|l| {
            let f = state.chain.frames[l.frame];
            l.vertices().iter().map(|v| f * v).collect()
        })
        .collect();
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for p in links.iter().flatten() {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    for (c, r) in state.points.iter().zip(radii) {
        lo = lo.inf(&(c - nalgebra::Vector3::repeat(*r)));
        hi = hi.sup(&(c + nalgebra::Vector3::repeat(*r)));
    }
    let views = [
        ("front (x right, z up)", 0usize),
        ("side (y right, z up)", 1usize),
    ];
    let width = |axis: usize| (hi[axis] - lo[axis] + 2.0 * MARGIN) * SCALE;
    let height = (hi.z - lo.z + 2.0 * MARGIN) * SCALE;
    let total_w = width(0) + width(1);
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{:.0}\" viewBox=\"0 0 {:.1} {:.1}\">",
        total_w,
        height + 30.0,
        total_w,
        height + 30.0
    );
    let _ = writeln!(
        svg,
        "<text x=\"8\" y=\"20\" font-family=\"sans-serif\" font-size=\"14\">{}</text>",
        escape(title)
    );
    let mut x0 = 0.0;
    for (name, axis) in views {
        let to_px = |p: &Point3<f64>| {
            (
                x0 + (p[axis] - lo[axis] + MARGIN) * SCALE,
                30.0 + (hi.z - p.z + MARGIN) * SCALE,
            )
        };
        let _ = writeln!(
            svg,
            "<g><title>{name}</title><text x=\"{:.1}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"12\">{name}</text>",
            x0 + 8.0,
            height + 24.0
        );
        for (l, pts) in model.links.iter().zip(&links) {
            let projected: Vec<(f64, f64)> = pts.iter().map(to_px).collect();
            let hull = convex_hull(projected);
            let path: Vec<String> = hull.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
            let _ = writeln!(
                svg,
                "<polygon points=\"{}\" fill=\"#dddddd\" stroke=\"#333333\" stroke-width=\"1\"><title>{}</title></polygon>",
                path.join(" "),
                escape(&l.link)
            );
        }
        for (c, r) in state.points.iter().zip(radii) {
            let (x, y) = to_px(c);
            let _ = writeln!(
                svg,
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{:.1}\" fill=\"#1f77b4\" fill-opacity=\"0.15\" stroke=\"#1f77b4\" stroke-width=\"1\"/>",
                r * SCALE
            );
        }
        let _ = writeln!(svg, "</g>");
        x0 += width(axis);
    }
    svg.push_str("</svg>\n");
    svg
}

pub(super) fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Andrew's monotone chain; counter-clockwise, without collinear points.
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::convex_hull;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let pts = vec![
            (0.0, 0.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (0.5, 0.5),
            (0.2, 0.7),
        ];
        let h = convex_hull(pts);
        assert_eq!(h.len(), 4);
        assert!(h.contains(&(1.0, 1.0)) && !h.contains(&(0.5, 0.5)));
    }
}
