//! A C and sigma search ([`crate::svm::tune`]) for people: its rounds as a text table,
//! and a heat map of CV FPR and TPR over the grid, one cell per (C, sigma), the settings
//! later rounds kept outlined and the chosen one marked (plain SVG: a grid of cells needs
//! no plotting library).

use std::fmt::Write as _;

use super::robot_svg::escape;
use super::text::table;
use crate::svm::tune::TuneTable;

const CELL: f64 = 64.0;
const LEFT: f64 = 78.0;
const TOP: f64 = 52.0;
const GAP: f64 = 48.0;

/// Two panels (FPR, TPR) of the first round's grid, C across and sigma down.
pub fn tune_heat_map(t: &TuneTable, title: &str) -> String {
    let grid = &t.grid().rows;
    let mut cs: Vec<f64> = grid.iter().map(|r| r.c).collect();
    let mut sigmas: Vec<f64> = grid.iter().map(|r| r.sigma).collect();
    for v in [&mut cs, &mut sigmas] {
        v.sort_by(f64::total_cmp);
        v.dedup();
    }
    let panel_w = CELL * cs.len() as f64;
    let panel_h = CELL * sigmas.len() as f64;
    let width = LEFT + 2.0 * panel_w + GAP + 20.0;
    let height = TOP + panel_h + 70.0;
    let fpr_max = grid.iter().map(|r| r.fpr_at_floor).fold(1e-9, f64::max);
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" font-family="sans-serif" font-size="11">
<rect width="100%" height="100%" fill="white"/>
<text x="{:.0}" y="18" font-size="14" text-anchor="middle">{}</text>
"#,
        width / 2.0,
        escape(title)
    );
    let kept = |c: f64, s: f64, round: usize| {
        t.rounds
            .get(round)
            .is_some_and(|r| r.rows.iter().any(|row| row.c == c && row.sigma == s))
    };
    let panels = [
        "CV FPR at the TPR floor (lower is safer)",
        "CV TPR with the Gamma offset",
    ];
    for (p, label) in panels.iter().enumerate() {
        let x0 = LEFT + p as f64 * (panel_w + GAP);
        let _ = writeln!(
            svg,
            r#"<text x="{:.0}" y="{:.0}" text-anchor="middle">{label}</text>"#,
            x0 + panel_w / 2.0,
            TOP - 10.0
        );
        for row in grid {
            let i = cs.iter().position(|&c| c == row.c).unwrap_or(0);
            let j = sigmas.iter().position(|&s| s == row.sigma).unwrap_or(0);
            let (x, y) = (x0 + i as f64 * CELL, TOP + j as f64 * CELL);
            // 0 = best (pale), 1 = worst (dark red).
            let (badness, text) = if p == 0 {
                let f = row.fpr_at_floor;
                (f / fpr_max, format!("{:.2}%", 100.0 * f))
            } else {
                (1.0 - row.tpr, format!("{:.1}%", 100.0 * row.tpr))
            };
            let _ = writeln!(
                svg,
                r#"<rect x="{x:.0}" y="{y:.0}" width="{CELL:.0}" height="{CELL:.0}" fill="{}" stroke="white"/>"#,
                shade(badness)
            );
            let ink = if badness > 0.6 { "white" } else { "black" };
            let _ = writeln!(
                svg,
                r#"<text x="{:.0}" y="{:.0}" text-anchor="middle" fill="{ink}">{text}</text>"#,
                x + CELL / 2.0,
                y + CELL / 2.0 + 4.0
            );
            let outline = (1..t.rounds.len())
                .filter(|&r| kept(row.c, row.sigma, r))
                .count();
            if outline > 0 {
                let _ = writeln!(
                    svg,
                    r#"<rect x="{:.0}" y="{:.0}" width="{:.0}" height="{:.0}" fill="none" stroke="black" stroke-width="{outline}"/>"#,
                    x + 2.0,
                    y + 2.0,
                    CELL - 4.0,
                    CELL - 4.0
                );
            }
            if row.c == t.c && row.sigma == t.sigma {
                let _ = writeln!(
                    svg,
                    r#"<text x="{:.0}" y="{:.0}" font-size="16" text-anchor="middle" fill="{ink}">*</text>"#,
                    x + CELL / 2.0,
                    y + 18.0
                );
            }
        }
        for (i, c) in cs.iter().enumerate() {
            let _ = writeln!(
                svg,
                r#"<text x="{:.0}" y="{:.0}" text-anchor="middle">{}</text>"#,
                x0 + (i as f64 + 0.5) * CELL,
                TOP + panel_h + 16.0,
                number(*c)
            );
        }
        let _ = writeln!(
            svg,
            r#"<text x="{:.0}" y="{:.0}" text-anchor="middle">C</text>"#,
            x0 + panel_w / 2.0,
            TOP + panel_h + 32.0
        );
    }
    for (j, s) in sigmas.iter().enumerate() {
        let _ = writeln!(
            svg,
            r#"<text x="{:.0}" y="{:.0}" text-anchor="end">{s:.3}</text>"#,
            LEFT - 6.0,
            TOP + (j as f64 + 0.5) * CELL + 4.0
        );
    }
    let _ = writeln!(
        svg,
        r#"<text x="14" y="{:.0}" transform="rotate(-90 14 {:.0})" text-anchor="middle">sigma (m)</text>"#,
        TOP + panel_h / 2.0,
        TOP + panel_h / 2.0
    );
    let _ = writeln!(
        svg,
        r#"<text x="{LEFT:.0}" y="{:.0}">round 1: {} points per setting; outlined: kept for later rounds; *: chosen (TPR floor {:.1}%, Gamma offset {})</text>"#,
        height - 12.0,
        t.grid().points,
        100.0 * t.tpr_floor,
        t.gamma_offset
    );
    svg.push_str("</svg>\n");
    svg
}

/// White to dark red.
fn shade(badness: f64) -> String {
    let b = badness.clamp(0.0, 1.0);
    let (r, g, bl) = (255.0 - 115.0 * b, 245.0 - 225.0 * b, 240.0 - 220.0 * b);
    format!("rgb({r:.0},{g:.0},{bl:.0})")
}

fn number(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// The halving's rounds, each setting's pooled CV result (the chosen one starred).
pub fn tune_table(t: &TuneTable) -> String {
    let mut out = format!(
        "C and sigma by successive halving (median feature distance {:.4}, {} folds; ranked by FPR where TPR reaches {:.2}%; FPR and TPR with the Gamma offset {}):\n",
        t.distance_scale,
        t.folds,
        100.0 * t.tpr_floor,
        t.gamma_offset
    );
    let last = t.rounds.len() - 1;
    for (r, round) in t.rounds.iter().enumerate() {
        out += &format!(
            "round {}: {} points, {} basis vectors\n",
            r + 1,
            round.points,
            round.k_max
        );
        let rows: Vec<Vec<String>> = round
            .rows
            .iter()
            .map(|row| {
                let chosen = r == last && row.c == t.c && row.sigma == t.sigma;
                vec![
                    format!("{}{:.4}", if chosen { "* " } else { "  " }, row.c),
                    format!("{:.4}", row.sigma),
                    format!("{:.4}%", 100.0 * row.fpr_at_floor),
                    format!("{:.4}", row.threshold_at_floor),
                    format!("{:.4}%", 100.0 * row.fpr),
                    format!("{:.4}%", 100.0 * row.tpr),
                    format!("{:.0}", row.mean_basis),
                ]
            })
            .collect();
        out += &table(
            &[
                "C",
                "sigma",
                "FPR at floor",
                "Gamma there",
                "FPR",
                "TPR",
                "basis",
            ],
            &rows,
        );
    }
    out
}
