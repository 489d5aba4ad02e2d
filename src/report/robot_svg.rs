//! `tandem robot show --svg` and `tandem setup show --svg`: arms at one configuration in
//! orthographic views (front: x-z, side: y-z, top: x-y), each link's collision-mesh
//! outline (the convex hull of its projected vertices) under its collision spheres
//! (circles: an orthographic view of a sphere is a circle of the same radius). Plain SVG
//! text.

use std::fmt::Write as _;

use nalgebra::Point3;

use crate::kinematics::collision::CollisionModel;
use crate::kinematics::ArmState;

/// Pixels per metre and the margin around each view (m) of `robot show`.
const SCALE: f64 = 400.0;
const MARGIN: f64 = 0.1;

/// One arm to draw, everything in the world frame.
pub struct ArmDrawing {
    pub name: String,
    /// Each link's name and collision-mesh vertices (empty without meshes).
    pub links: Vec<(String, Vec<Point3<f64>>)>,
    pub centres: Vec<Point3<f64>>,
    pub radii: Vec<f64>,
    /// Where the name is written (the base), when names are shown.
    pub label_at: Option<Point3<f64>>,
}

/// An orthographic view: its caption and the world axes drawn right and up.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub name: &'static str,
    pub right: usize,
    pub up: usize,
}

pub const FRONT: View = View {
    name: "front (x right, z up)",
    right: 0,
    up: 2,
};
pub const SIDE: View = View {
    name: "side (y right, z up)",
    right: 1,
    up: 2,
};
pub const TOP: View = View {
    name: "top (x right, y up)",
    right: 0,
    up: 1,
};

/// How the views are drawn.
#[derive(Debug, Clone, Copy)]
pub struct DrawOptions {
    /// Pixels per metre.
    pub scale: f64,
    /// A 0.5 m bar under each view.
    pub scale_bar: bool,
}

/// Sphere colours by arm (matplotlib's first four).
const ARM_COLOURS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];

/// Renders the front and side views of arm `name`; `state` is its forward kinematics at
/// the configuration (frames and sphere centres), `radii` the spheres' radii in the
/// robot's point order.
pub fn robot_views(
    name: &str,
    model: &CollisionModel,
    state: &ArmState,
    radii: &[f64],
    title: &str,
) -> String {
    let arm = ArmDrawing {
        name: name.to_string(),
        links: link_vertices(model, state),
        centres: state.points.clone(),
        radii: radii.to_vec(),
        label_at: None,
    };
    let options = DrawOptions {
        scale: SCALE,
        scale_bar: false,
    };
    arm_views(&[arm], &[FRONT, SIDE], title, options)
}

/// World-frame collision-mesh vertices of each link of `model` at `state`.
pub fn link_vertices(model: &CollisionModel, state: &ArmState) -> Vec<(String, Vec<Point3<f64>>)> {
    model
        .links
        .iter()
        .map(|l| {
            let f = state.chain.frames[l.frame];
            (l.link.clone(), l.vertices().iter().map(|v| f * v).collect())
        })
        .collect()
}

/// Renders `arms` in `views` side by side: per view one `<g class="arm">` per arm
/// (`data-arm` its name) with a polygon per link outline (the convex hull of its
/// projected vertices) and a circle per sphere.
pub fn arm_views(arms: &[ArmDrawing], views: &[View], title: &str, o: DrawOptions) -> String {
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for arm in arms {
        for p in arm.links.iter().flat_map(|(_, v)| v).chain(&arm.label_at) {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        for (c, r) in arm.centres.iter().zip(&arm.radii) {
            lo = lo.inf(&(c - nalgebra::Vector3::repeat(*r)));
            hi = hi.sup(&(c + nalgebra::Vector3::repeat(*r)));
        }
    }
    let extent = |axis: usize| (hi[axis] - lo[axis] + 2.0 * MARGIN) * o.scale;
    let height = views.iter().map(|v| extent(v.up)).fold(0.0, f64::max);
    // Room under the views for the captions (and the scale bars).
    let foot = if o.scale_bar { 50.0 } else { 30.0 };
    let total_w: f64 = views.iter().map(|v| extent(v.right)).sum();
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{:.0}\" viewBox=\"0 0 {:.1} {:.1}\">",
        total_w,
        height + foot,
        total_w,
        height + foot
    );
    let _ = writeln!(
        svg,
        "<text x=\"8\" y=\"20\" font-family=\"sans-serif\" font-size=\"14\">{}</text>",
        escape(title)
    );
    let mut x0 = 0.0;
    for view in views {
        let (right, up) = (view.right, view.up);
        let to_px = |p: &Point3<f64>| {
            (
                x0 + (p[right] - lo[right] + MARGIN) * o.scale,
                30.0 + (hi[up] - p[up] + MARGIN) * o.scale,
            )
        };
        let name = view.name;
        let _ = writeln!(
            svg,
            "<g><title>{name}</title><text x=\"{:.1}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"12\">{name}</text>",
            x0 + 8.0,
            height + 24.0
        );
        for (k, arm) in arms.iter().enumerate() {
            let colour = ARM_COLOURS[k % ARM_COLOURS.len()];
            let _ = writeln!(svg, "<g class=\"arm\" data-arm=\"{}\">", escape(&arm.name));
            for (link, pts) in &arm.links {
                let projected: Vec<(f64, f64)> = pts.iter().map(to_px).collect();
                let hull = convex_hull(projected);
                let path: Vec<String> =
                    hull.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
                let _ = writeln!(
                    svg,
                    "<polygon points=\"{}\" fill=\"#dddddd\" stroke=\"#333333\" stroke-width=\"1\"><title>{}</title></polygon>",
                    path.join(" "),
                    escape(link)
                );
            }
            for (c, r) in arm.centres.iter().zip(&arm.radii) {
                let (x, y) = to_px(c);
                let _ = writeln!(
                    svg,
                    "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{:.1}\" fill=\"{colour}\" fill-opacity=\"0.15\" stroke=\"{colour}\" stroke-width=\"1\"/>",
                    r * o.scale
                );
            }
            if let Some(at) = &arm.label_at {
                let (x, y) = to_px(at);
                let _ = writeln!(
                    svg,
                    "<text x=\"{:.1}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"12\" fill=\"{colour}\">{}</text>",
                    x + 4.0,
                    y + 14.0,
                    escape(&arm.name)
                );
            }
            let _ = writeln!(svg, "</g>");
        }
        if o.scale_bar {
            // 0.5 m: short enough to fit under the smallest view (0.2 m margins + a sphere).
            let (bx, by, len) = (x0 + 8.0, height + 36.0, 0.5 * o.scale);
            let _ = writeln!(
                svg,
                "<g class=\"scale-bar\"><line x1=\"{bx:.1}\" y1=\"{by:.1}\" x2=\"{:.1}\" y2=\"{by:.1}\" stroke=\"#000000\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\" font-family=\"sans-serif\" font-size=\"11\">0.5 m</text></g>",
                bx + len,
                bx + len + 6.0,
                by + 4.0
            );
        }
        let _ = writeln!(svg, "</g>");
        x0 += extent(right);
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
