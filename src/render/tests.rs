//! Tests of the renderer.

use super::*;

/// Fresh empty directory under the system temp dir, unique per test and process.
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("biofilm-dpd-render-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 24, "{} too short", path.display());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

/// Names of the files in `dir`.
fn file_names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

/// Samples `f` on an nx x ny node grid with spacing (dx, dy) from the origin.
fn sample(nx: usize, ny: usize, dx: f64, dy: f64, f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
    (0..nx * ny).map(|i| f((i % nx) as f64 * dx, (i / nx) as f64 * dy)).collect()
}

/// Synthetic channel: walls 1 r_c thick below y = 0 and above y = 20 in a 50 x 22
/// domain, a half-disc biofilm mound of radius 5 centred at (15, 0), particles on a
/// square lattice of the given spacing, parabolic flow and a `c_s` that is zero in the
/// mound and rises to 1 over 8 r_c away from it. Bins are `bin` r_c wide.
fn synthetic_frame(spacing: f64, bin: f64) -> Frame {
    let (lx, ly, x0, y0) = (50.0, 22.0, 0.0, -1.0);
    let mound = |x: f64, y: f64| (x - 15.0).hypot(y) - 5.0;
    let mut particles = Vec::new();
    let (mx, my) = ((lx / spacing) as usize, (ly / spacing) as usize);
    for j in 0..my {
        for i in 0..mx {
            let x = x0 + (i as f64 + 0.5) * spacing;
            let y = y0 + (j as f64 + 0.5) * spacing;
            let kind = if !(0.0..=20.0).contains(&y) {
                Kind::Wall
            } else if mound(x, y) < 0.0 {
                Kind::Biofilm
            } else {
                Kind::Fluid
            };
            let c_b = (1.0 + mound(x, y) / 2.0).max(0.0);
            particles.push(ParticleView { x, y, kind, c_b });
        }
    }
    let (nx, ny) = ((lx / bin) as usize, (ly / bin) as usize);
    let (mut vx, mut vy, mut c_s, mut frac_wall) = (vec![], vec![], vec![], vec![]);
    for iy in 0..ny {
        for ix in 0..nx {
            let x = x0 + (ix as f64 + 0.5) * bin;
            let y = y0 + (iy as f64 + 0.5) * bin;
            let inside = (y + 0.5 * bin).min(20.0) - (y - 0.5 * bin).max(0.0);
            let wall = 1.0 - inside.max(0.0) / bin;
            let d = mound(x, y);
            let u = if wall > 0.5 || d < 0.0 { 0.0 } else { y * (20.0 - y) / 100.0 };
            vx.push(u);
            vy.push(if d < 2.0 && d > 0.0 { 0.2 * u } else { 0.0 });
            c_s.push((d / 8.0).clamp(0.0, 1.0));
            frac_wall.push(wall);
        }
    }
    Frame {
        particles,
        field: BinnedField { nx, ny, x0, y0, lx, ly, vx, vy, c_s, frac_wall },
        label: "t = 120, k4 = 2.0, g = 0.02".to_string(),
    }
}

#[test]
fn linear_field_segments_lie_on_iso_line() {
    let (nx, ny, dx, dy) = (23, 17, 0.7, 0.45);
    let f = |x: f64, y: f64| 0.3 * x - 0.8 * y + 0.1;
    let values = sample(nx, ny, dx, dy, f);
    for level in [-5.0, -2.34, 0.0, 1.0, 3.3] {
        let segs = contour_segments(&values, nx, ny, 0.0, 0.0, dx, dy, level);
        assert!(!segs.is_empty(), "level {level}");
        for p in segs.iter().flatten() {
            assert!((f(p.0, p.1) - level).abs() < 1e-12, "{p:?} off level {level}");
        }
    }
    let none = contour_segments(&values, nx, ny, 0.0, 0.0, dx, dy, 100.0);
    assert!(none.is_empty());
}

#[test]
fn vertical_iso_line_has_full_length() {
    let (nx, ny, dx, dy) = (10, 8, 1.0, 0.5);
    let values = sample(nx, ny, dx, dy, |x, _| x);
    let segs = contour_segments(&values, nx, ny, 2.0, 1.0, dx, dy, 4.3);
    let len: f64 = segs.iter().map(|[a, b]| (b.0 - a.0).hypot(b.1 - a.1)).sum();
    assert_eq!(segs.len(), ny - 1);
    assert!((len - (ny - 1) as f64 * dy).abs() < 1e-12);
    assert!(segs.iter().flatten().all(|p| (p.0 - 6.3).abs() < 1e-12));
}

#[test]
fn radial_field_gives_closed_circle() {
    let (n, h, r) = (41, 0.1, 1.27); // 1.3 would hit nodes: 5-12-13 triangle
    let centre = (2.0, 2.0);
    let dist = |x: f64, y: f64| (x - centre.0).hypot(y - centre.1);
    let values = sample(n, n, h, h, dist);
    let segs = contour_segments(&values, n, n, 0.0, 0.0, h, h, r);
    assert!(segs.len() > 40);
    // Chord interpolation of r along an edge errs by at most about h^2 / (2 r).
    for p in segs.iter().flatten() {
        assert!((dist(p.0, p.1) - r).abs() < h * h / r, "{p:?}");
    }
    // Closed and continuous: every endpoint is shared by exactly two segments.
    let ends: Vec<(f64, f64)> = segs.iter().flatten().copied().collect();
    for p in &ends {
        assert_eq!(ends.iter().filter(|q| *q == p).count(), 2, "{p:?}");
    }
    let perimeter: f64 = segs.iter().map(|[a, b]| (b.0 - a.0).hypot(b.1 - a.1)).sum();
    assert!((perimeter / (2.0 * std::f64::consts::PI * r) - 1.0).abs() < 0.01);
}

#[test]
fn saddle_follows_cell_mean() {
    // Corners (0,0) and (1,1) high, (1,0) and (0,1) low.
    let joined = contour_segments(&[1.0, 0.0, 0.0, 1.2], 2, 2, 0.0, 0.0, 1.0, 1.0, 0.5);
    let split = contour_segments(&[1.0, 0.0, 0.0, 0.8], 2, 2, 0.0, 0.0, 1.0, 1.0, 0.55);
    assert_eq!(joined.len(), 2);
    assert_eq!(split.len(), 2);
    // Mean above the level: the low corners (1,0) and (0,1) are cut off, so each
    // segment joins the bottom edge to the right edge or the top edge to the left edge.
    let touches = |s: &[(f64, f64); 2], f: &dyn Fn((f64, f64)) -> bool| f(s[0]) || f(s[1]);
    for s in &joined {
        let bottom_right = touches(s, &|p| p.1 == 0.0) && touches(s, &|p| p.0 == 1.0);
        let top_left = touches(s, &|p| p.1 == 1.0) && touches(s, &|p| p.0 == 0.0);
        assert!(bottom_right || top_left, "{s:?}");
    }
    // Mean below: the high corners (0,0) and (1,1) are cut off.
    for s in &split {
        let bottom_left = touches(s, &|p| p.1 == 0.0) && touches(s, &|p| p.0 == 0.0);
        let top_right = touches(s, &|p| p.1 == 1.0) && touches(s, &|p| p.0 == 1.0);
        assert!(bottom_left || top_right, "{s:?}");
    }
}

#[test]
fn missing_data_cells_are_skipped() {
    let mut values = sample(3, 2, 1.0, 1.0, |x, _| x);
    values[2] = f64::NAN;
    let segs = contour_segments(&values, 3, 2, 0.0, 0.0, 1.0, 1.0, 1.5);
    assert!(segs.is_empty());
    let segs = contour_segments(&values, 3, 2, 0.0, 0.0, 1.0, 1.0, 0.5);
    assert_eq!(segs, vec![[(0.5, 0.0), (0.5, 1.0)]]);
}

#[test]
fn colours_stay_distinct_in_greyscale() {
    let (w, f, b) = (luminance(WALL_COLOR), luminance(FLUID_COLOR), luminance(BIOFILM_COLOR));
    assert!(w + 60.0 < f && f + 40.0 < b, "{w} {f} {b}");
    let lum: Vec<f64> = (0..=100).map(|i| luminance(biomass_color(i as f64 / 100.0))).collect();
    assert!(lum.windows(2).all(|p| p[1] > p[0]), "{lum:?}");
    assert!(lum[100] - lum[0] > 120.0);
    assert_eq!(biomass_color(f64::NAN), biomass_color(0.0));
    assert_eq!(biomass_color(2.0), BIOMASS_STOPS[3]);
}

#[test]
fn arrows_scale_to_longest() {
    let frame = synthetic_frame(1.0, 1.0);
    let arrows = velocity_arrows(&frame.field, 3.0);
    let longest = arrows.iter().map(|[a, b]| (b.0 - a.0).hypot(b.1 - a.1)).fold(0.0, f64::max);
    assert!((longest - 3.0).abs() < 1e-12);
    // Wall bins (the bottom and top rows of 22) carry no arrows.
    assert_eq!(arrows.len(), 50 * 20);
    let shape = arrow_shape((0.0, 0.0), (10.0, 0.0), 5.0).unwrap();
    assert!(shape.head.iter().all(|p| p.0 <= 10.0 && p.0 >= 6.9));
    let long = arrow_shape((0.0, 0.0), (100.0, 0.0), 5.0).unwrap();
    assert!(long.head.iter().all(|p| p.0 <= 100.0 && p.0 >= 95.0));
    assert!(arrow_shape((0.0, 0.0), (0.5, 0.0), 5.0).is_none());
}

#[test]
fn renders_png_of_expected_size_atomically() {
    let dir = temp_dir("frame");
    let frame = synthetic_frame(1.0, 2.0);
    assert!(frame.particles.len() > 500);
    let path = dir.join("frame.png");
    render_frame(&frame, &path, 400).unwrap();
    assert_eq!(png_size(&path), (400, 176));
    let bio = dir.join("biomass.png");
    render_biomass(&frame, &bio, 400).unwrap();
    let domain_w = biomass_domain_width(400);
    let h = (22.0 * domain_w as f64 / 50.0).round() as u32;
    assert_eq!(png_size(&bio), (400, h));
    assert_eq!(file_names(&dir), vec!["biomass.png", "frame.png"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_reported_with_path() {
    let dir = temp_dir("bad");
    let mut frame = synthetic_frame(2.0, 2.0);
    frame.field.c_s.pop();
    let path = dir.join("bad.png");
    let err = render_frame(&frame, &path, 200).unwrap_err();
    assert!(matches!(err, RenderError::InvalidFrame { .. }));
    assert!(err.to_string().contains("bad.png"), "{err}");
    let missing = dir.join("no-such-dir").join("x.png");
    let err = render_frame(&synthetic_frame(2.0, 2.0), &missing, 200).unwrap_err();
    assert!(err.to_string().contains("x.png"), "{err}");
    assert!(file_names(&dir).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Writes `sample.png` and `sample_biomass.png` (density 4 per r_c^2, 2 r_c bins) to the
/// directory in `RENDER_SAMPLE_DIR`, for looking at: run with `--ignored`.
#[test]
#[ignore]
fn write_sample_pngs() {
    let dir = PathBuf::from(std::env::var("RENDER_SAMPLE_DIR").unwrap());
    let frame = synthetic_frame(0.5, 2.0);
    render_frame(&frame, &dir.join("sample.png"), 1200).unwrap();
    render_biomass(&frame, &dir.join("sample_biomass.png"), 1200).unwrap();
}

#[test]
fn colour_bar_ticks_are_round_and_span_the_maximum() {
    let close = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    assert!(close(&colour_bar_ticks(1.0), &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]));
    assert!(close(&colour_bar_ticks(0.87), &[0.0, 0.2, 0.4, 0.6, 0.8]));
    assert!(close(&colour_bar_ticks(0.3), &[0.0, 0.1, 0.2, 0.3]));
    assert!(close(&colour_bar_ticks(12.0), &[0.0, 5.0, 10.0]));
    assert_eq!(colour_bar_ticks(0.0), vec![0.0]);
    assert_eq!(colour_bar_ticks(f64::NAN), vec![0.0]);
    for k in 1..2000 {
        let c = k as f64 * 0.0137;
        let t = colour_bar_ticks(c);
        assert!((3..=6).contains(&t.len()), "{c}: {t:?}");
        assert!(*t.last().unwrap() <= c * (1.0 + 1e-9));
    }
}
