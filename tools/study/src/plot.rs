//! PNG plots: a session's timeline (when each hand was engaged, every edit by kind, every
//! refusal, the export) and the distributions of the main measures by condition. Drawn with
//! `plotters` into a buffer and encoded with `png`; text uses the bundled DejaVu Sans
//! (assets/fonts), so the images do not depend on the machine's fonts.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::aggregate::{condition_of, flatten};
use crate::session::{SessionStats, EDIT_KINDS};
use crate::StatsError;

/// DejaVu Sans (assets/fonts/DejaVuSans.ttf; its licence is beside it).
const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// The measures the distribution plot shows, with their axis titles.
pub const DISTRIBUTION_MEASURES: [(&str, &str); 6] = [
    ("time_to_export_s", "time to export (s)"),
    ("events", "edit events"),
    ("refusals", "refused commands"),
    ("undo", "undo events"),
    ("hands.travel_left_m", "left hand travel (m)"),
    ("hands.travel_right_m", "right hand travel (m)"),
];

fn plot_err(path: &Path) -> impl Fn(String) -> StatsError + '_ {
    move |reason| StatsError::Plot {
        path: path.display().to_string(),
        reason,
    }
}

fn register_font() -> Result<(), String> {
    plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
        .map_err(|_| "the bundled font does not load".to_string())
}

/// Draws into an RGB buffer of `size` and writes it to `path` as PNG.
fn render_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), StatsError> {
    let err = plot_err(path);
    register_font().map_err(&err)?;
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        draw(&root).map_err(&err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let file = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| err(e.to_string()))?;
    w.write_image_data(&buf).map_err(|e| err(e.to_string()))?;
    w.finish().map_err(|e| err(e.to_string()))
}

/// A colour per edit kind (a fixed palette in [`EDIT_KINDS`] order).
fn kind_color(kind: &str) -> RGBColor {
    const PALETTE: [RGBColor; 11] = [
        RGBColor(230, 120, 20),
        RGBColor(240, 170, 60),
        RGBColor(40, 110, 200),
        RGBColor(120, 80, 180),
        RGBColor(120, 120, 120),
        RGBColor(20, 150, 160),
        RGBColor(90, 160, 60),
        RGBColor(40, 130, 70),
        RGBColor(0, 0, 0),
        RGBColor(200, 60, 140),
        RGBColor(150, 40, 100),
    ];
    let i = EDIT_KINDS.iter().position(|k| *k == kind).unwrap_or(0);
    PALETTE[i]
}

/// The timeline of one session as a PNG: one lane per hand (engaged controls as bars), one per
/// edit kind that occurs (a dot per event), one for refusals (a cross each), and the export
/// as a vertical line.
pub fn timeline_png(s: &SessionStats, path: &Path) -> Result<(), StatsError> {
    let mut lanes: Vec<String> = vec!["left hand".into(), "right hand".into()];
    let kinds: Vec<&str> = EDIT_KINDS
        .iter()
        .copied()
        .filter(|k| s.edits_by_kind.get(k).copied().unwrap_or(0) > 0)
        .collect();
    lanes.extend(kinds.iter().map(|k| k.replace('_', " ")));
    lanes.push("refused".into());
    let n = lanes.len() as f64;
    let lane_y = |i: usize| n - i as f64 - 0.5;
    let x_max = (s.duration_s.max(0.1) * 1.02).ceil();
    let height = 90 + 34 * lanes.len() as u32;
    let title = match (&s.study.participant, &s.study.condition) {
        (None, None) => format!("{} — {}", s.session, s.scene),
        _ => format!("{} — {} ({})", s.session, s.scene, s.study),
    };
    render_png(path, (1100, height), |root| {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(130)
            .build_cartesian_2d(0f64..x_max, 0f64..n)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(0)
            .x_desc("session time (s)")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(|x| e(&x))?;
        let colors = [RGBColor(70, 130, 220), RGBColor(230, 130, 40)];
        for (hand, color) in colors.iter().enumerate() {
            let y = lane_y(hand);
            chart
                .draw_series(s.engaged[hand].iter().map(|(a, b)| {
                    Rectangle::new([(*a, y - 0.3), (*b, y + 0.3)], color.mix(0.6).filled())
                }))
                .map_err(|x| e(&x))?;
        }
        for (k, kind) in kinds.iter().enumerate() {
            let y = lane_y(2 + k);
            let color = kind_color(kind);
            chart
                .draw_series(
                    s.timeline
                        .iter()
                        .filter(|t| t.kind == *kind)
                        .map(|t| Circle::new((t.time_s, y), 6, color.filled())),
                )
                .map_err(|x| e(&x))?;
        }
        let y = lane_y(lanes.len() - 1);
        chart
            .draw_series(
                s.refusal_list
                    .iter()
                    .map(|r| Cross::new((r.time_s, y), 7, RED.stroke_width(3))),
            )
            .map_err(|x| e(&x))?;
        if let Some(t) = s.time_to_export_s {
            chart
                .draw_series(LineSeries::new([(t, 0.0), (t, n)], BLACK.stroke_width(2)))
                .map_err(|x| e(&x))?;
        }
        for (i, name) in lanes.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(0.0, lane_y(i)));
            root.draw(&Text::new(
                name.clone(),
                (px - 122, py - 8),
                (FAMILY, 15).into_font(),
            ))
            .map_err(|x| e(&x))?;
        }
        Ok(())
    })
}

/// The distributions of [`DISTRIBUTION_MEASURES`] by condition as a PNG: one panel per
/// measure, one column per condition, a circle per session and a bar at the condition's mean.
pub fn distributions_png(sessions: &[SessionStats], path: &Path) -> Result<(), StatsError> {
    let mut conditions: Vec<&str> = sessions.iter().map(condition_of).collect();
    conditions.sort();
    conditions.dedup();
    let flat: Vec<_> = sessions
        .iter()
        .map(|s| {
            (
                conditions
                    .iter()
                    .position(|c| *c == condition_of(s))
                    .unwrap_or(0),
                flatten(s),
            )
        })
        .collect();
    let nc = conditions.len().max(1);
    render_png(path, (1200, 760), |base| {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let root = base
            .titled("Sessions by condition", (FAMILY, 22))
            .map_err(|x| e(&x))?;
        let panels = root.split_evenly((2, 3));
        for ((key, title), area) in DISTRIBUTION_MEASURES.iter().zip(panels.iter()) {
            let values: Vec<(usize, f64)> = flat
                .iter()
                .filter_map(|(c, m)| m.get(*key).map(|v| (*c, *v)))
                .collect();
            let y_max = values.iter().map(|v| v.1).fold(0.0, f64::max);
            let y_max = if y_max > 0.0 { y_max * 1.15 } else { 1.0 };
            let mut chart = ChartBuilder::on(area)
                .caption(*title, (FAMILY, 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(-0.5f64..(nc as f64 - 0.5), 0f64..y_max)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .label_style((FAMILY, 13))
                .draw()
                .map_err(|x| e(&x))?;
            chart
                .draw_series(values.iter().map(|(c, v)| {
                    Circle::new((*c as f64, *v), 6, RGBColor(40, 110, 200).stroke_width(2))
                }))
                .map_err(|x| e(&x))?;
            for (c, name) in conditions.iter().enumerate() {
                let vs: Vec<f64> = values.iter().filter(|v| v.0 == c).map(|v| v.1).collect();
                if !vs.is_empty() {
                    let mean = vs.iter().sum::<f64>() / vs.len() as f64;
                    let x = c as f64;
                    chart
                        .draw_series(LineSeries::new(
                            [(x - 0.25, mean), (x + 0.25, mean)],
                            BLACK.stroke_width(3),
                        ))
                        .map_err(|x| e(&x))?;
                }
                let (px, py) = chart.backend_coord(&(c as f64, 0.0));
                let label = format!("{name} (n={})", vs.len());
                let w = 7 * label.chars().count() as i32 / 2;
                base.draw(&Text::new(
                    label,
                    (px - w, py + 8),
                    (FAMILY, 13).into_font(),
                ))
                .map_err(|x| e(&x))?;
            }
        }
        Ok(())
    })
}
