//! The SVG figures of `ttmr run` (docs/scenario.md#output-files): outlines thinned by distance so
//! they do not overlap, start and end markers, time labels, the headings-and-hitch figure with a
//! panel per trailer, and print figures (`[output] figure_width`, `figure_title`).

mod support;

use std::path::{Path, PathBuf};
use support::{assert_success, read, stderr, temp_dir, ttmr};

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

fn run(dir: &Path, name: &str, sets: &[&str]) {
    let mut command = ttmr();
    command.arg("run").arg(scenario(name)).arg("--out").arg(dir);
    for set in sets {
        command.arg("--set").arg(set);
    }
    assert_success(&command.output().unwrap());
}

/// The value of attribute `name` in an SVG element's text.
fn attribute<'a>(element: &'a str, name: &str) -> Option<&'a str> {
    let start = element.find(&format!(" {name}=\""))? + name.len() + 3;
    let end = start + element[start..].find('"')?;
    Some(&element[start..end])
}

/// Every element `<tag …>` of a document, as its text up to `>`.
fn elements<'a>(svg: &'a str, tag: &str) -> Vec<&'a str> {
    svg.match_indices(&format!("<{tag} "))
        .map(|(at, _)| &svg[at..at + svg[at..].find('>').unwrap()])
        .collect()
}

/// The bounding box (x_lo, y_lo, x_hi, y_hi), px, of a polygon element.
fn bounding_box(polygon: &str) -> (f64, f64, f64, f64) {
    let points: Vec<(f64, f64)> = attribute(polygon, "points")
        .unwrap()
        .split(' ')
        .map(|p| {
            let (x, y) = p.split_once(',').unwrap();
            (x.parse().unwrap(), y.parse().unwrap())
        })
        .collect();
    points.iter().fold(
        (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ),
        |b, p| (b.0.min(p.0), b.1.min(p.1), b.2.max(p.0), b.3.max(p.1)),
    )
}

fn overlap(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

#[test]
fn reversing_outlines_do_not_overlap_and_carry_their_times() {
    let dir = temp_dir("figures", "reverse");
    run(&dir, "reverse.toml", &[]);
    let svg = read(dir.join("path.svg"));
    let polygons = elements(&svg, "polygon");
    let robots: Vec<_> = polygons
        .iter()
        .filter(|p| attribute(p, "stroke") == Some("#1f5fbf"))
        .map(|p| bounding_box(p))
        .collect();
    let trailers: Vec<_> = polygons
        .iter()
        .filter(|p| attribute(p, "stroke") == Some("#d9731a"))
        .map(|p| bounding_box(p))
        .collect();
    assert_eq!(robots.len(), trailers.len());
    assert!((3..=9).contains(&robots.len()), "{} outlines", robots.len());
    // With outlines every 5 s (the old figure), the robot at t = 0 lay on the trailer at 5 s.
    for k in 1..robots.len() {
        for (a, b) in [
            (robots[k - 1], robots[k]),
            (robots[k - 1], trailers[k]),
            (trailers[k - 1], robots[k]),
            (trailers[k - 1], trailers[k]),
        ] {
            assert!(!overlap(a, b), "outlines {} and {k} overlap", k - 1);
        }
    }
    // One time label per outline, from 0 s to the end of the run (30 s).
    let labels: Vec<&str> = svg
        .match_indices("paint-order=\"stroke\">")
        .map(|(at, m)| {
            let text = &svg[at + m.len()..];
            &text[..text.find('<').unwrap()]
        })
        .collect();
    assert_eq!(labels.len(), robots.len(), "{labels:?}");
    assert_eq!(labels.first(), Some(&"0 s"));
    assert_eq!(labels.last(), Some(&"30 s"));
    // Start (disc) and end (square) of q and of n.
    assert_eq!(elements(&svg, "circle").len(), 2);
    let ends = elements(&svg, "rect")
        .into_iter()
        .filter(|r| attribute(r, "stroke") == Some("white"))
        .count();
    assert_eq!(ends, 2);
    assert!(svg.contains("outline every ") && svg.contains("● start ■ end"));
}

#[test]
fn the_hitch_figure_has_the_headings_and_a_panel_per_trailer() {
    let dir = temp_dir("figures", "hitch");
    run(&dir, "paper-sharp-turns.toml", &["stop.t_end=5"]);
    let single = read(dir.join("hitch_angle.svg"));
    for text in [
        "θ_q (robot)",
        "θ_n (trailer)",
        "Δθ = θ_n − θ_q",
        "hitch angle Δθ [deg]",
    ] {
        assert!(single.contains(text), "{text} missing");
    }
    assert_eq!(elements(&single, "clipPath").len(), 2);

    run(&dir, "chain-reverse.toml", &["stop.t_end=5"]);
    let chain = read(dir.join("hitch_angle.svg"));
    for text in [
        "θ_q (robot)",
        "θ_n1 (trailer 1)",
        "θ_n2 (trailer 2)",
        "Δθ_1 [deg]",
        "Δθ_2 [deg]",
        "Δθ_2 = θ_n2 − θ_n1",
    ] {
        assert!(chain.contains(text), "{text} missing");
    }
    assert_eq!(elements(&chain, "clipPath").len(), 3);
}

#[test]
fn print_figures_are_one_column_wide_with_text_of_at_least_8_pt() {
    let dir = temp_dir("figures", "print");
    run(&dir, "paper-sharp-turns.toml", &["stop.t_end=20"]);
    assert!(read(dir.join("path.svg")).contains("paper-sharp-turns: path"));
    run(
        &dir,
        "paper-sharp-turns.toml",
        &[
            "stop.t_end=20",
            "output.figure_width=0.0889",
            "output.figure_title=false",
        ],
    );
    for file in [
        "path.svg",
        "hitch_angle.svg",
        "swivel_disturbance.svg",
        "torques.svg",
    ] {
        let svg = read(dir.join(file));
        let root = elements(&svg, "svg")[0];
        assert_eq!(attribute(root, "width"), Some("88.90mm"), "{file}");
        let view_width: f64 = attribute(root, "viewBox")
            .unwrap()
            .split(' ')
            .nth(2)
            .unwrap()
            .parse()
            .unwrap();
        assert!((view_width - 252.0).abs() < 1e-9, "{file}: {view_width} pt");
        // Every text size, in pt (the viewBox is in pt), is at least 8.
        let sizes: Vec<f64> = svg
            .match_indices("font-size=\"")
            .map(|(at, m)| {
                let rest = &svg[at + m.len()..];
                rest[..rest.find('"').unwrap()].parse().unwrap()
            })
            .collect();
        assert!(!sizes.is_empty());
        assert!(sizes.iter().all(|&s| s >= 8.0), "{file}: {sizes:?}");
        assert!(!svg.contains("paper-sharp-turns"), "{file} has a title");
    }

    let output = ttmr()
        .arg("run")
        .arg(scenario("paper-sharp-turns.toml"))
        .arg("--out")
        .arg(&*dir)
        .args(["--set", "output.figure_width=3.5"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let message = stderr(&output);
    assert!(
        message.contains("output.figure_width = 3.5: must be in [0.02, 1] m"),
        "{message}"
    );
}

/// The texts of the labels and the note of a path figure as (text, box (x_lo, y_lo, x_hi, y_hi)
/// in px), the box estimated for DejaVu Sans, wider than most sans-serif fonts: digits 1303/2048 em,
/// space and point 651/2048 em, other characters 0.6 em; 0.76 em ascent, 0.24 em descent.
fn text_boxes(svg: &str, font: f64) -> Vec<(String, (f64, f64, f64, f64))> {
    elements(svg, "text")
        .into_iter()
        .filter(|t| t.contains("paint-order") || attribute(t, "fill") == Some("#555"))
        .map(|t| {
            let start = svg.find(t).unwrap() + t.len() + 1;
            let text = svg[start..start + svg[start..].find('<').unwrap()].to_string();
            let size: f64 = attribute(t, "font-size").map_or(font, |s| s.parse().unwrap());
            let x: f64 = attribute(t, "x").unwrap().parse().unwrap();
            let y: f64 = attribute(t, "y").unwrap().parse().unwrap();
            let em: f64 = text
                .chars()
                .map(|c| match c {
                    '0'..='9' => 1303.0 / 2048.0,
                    ' ' | '.' => 651.0 / 2048.0,
                    _ => 0.6,
                })
                .sum();
            let width = em * size;
            (text, (x, y - 0.76 * size, x + width, y + 0.24 * size))
        })
        .collect()
}

#[test]
fn time_labels_and_the_note_stay_clear_of_the_outlines_and_of_each_other() {
    let dir = temp_dir("figures", "labels");
    for (name, sets, font) in [
        ("reverse.toml", vec![], 12.0),
        (
            "reverse.toml",
            vec!["output.figure_width=0.0889", "output.figure_title=false"],
            8.0,
        ),
        (
            "paper-sharp-turns.toml",
            vec!["output.figure_width=0.0889", "output.figure_title=false"],
            8.0,
        ),
        ("reverse-parking.toml", vec![], 12.0),
    ] {
        run(&dir, name, &sets);
        let svg = read(dir.join("path.svg"));
        let outlines: Vec<_> = elements(&svg, "polygon")
            .iter()
            .map(|p| bounding_box(p))
            .collect();
        let texts = text_boxes(&svg, font);
        assert!(texts.len() >= 4, "{name}: {texts:?}");
        assert!(texts.iter().any(|(t, _)| t.starts_with("outline every")));
        for (k, (text, b)) in texts.iter().enumerate() {
            for outline in &outlines {
                assert!(
                    !overlap(*b, *outline),
                    "{name} {sets:?}: `{text}` {b:?} lies on an outline {outline:?}"
                );
            }
            for (other, c) in &texts[k + 1..] {
                assert!(!overlap(*b, *c), "{name}: `{text}` and `{other}` overlap");
            }
        }
    }
}

/// The width and height of a PNG, from its IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (word(16), word(20))
}

#[test]
fn figures_are_written_as_pdf_and_png_when_asked_and_old_ones_removed() {
    let dir = temp_dir("figures", "formats");
    let stems = ["path", "hitch_angle", "swivel_disturbance", "torques"];
    let print = ["stop.t_end=8", "output.figure_width=0.0889"];
    let mut command = ttmr();
    command
        .arg("run")
        .arg(scenario("reverse.toml"))
        .arg("--out")
        .arg(&*dir);
    for set in print {
        command.args(["--set", set]);
    }
    assert_success(&command.args(["--figures", "svg,pdf,png"]).output().unwrap());
    for stem in stems {
        let pdf = std::fs::read(dir.join(format!("{stem}.pdf"))).unwrap();
        assert!(pdf.starts_with(b"%PDF-"), "{stem}.pdf");
        let text = String::from_utf8_lossy(&pdf);
        // One IEEE column: 3.5 in = 252 pt wide; the text embedded in DejaVu Sans.
        let media_box = &text[text.find("/MediaBox [").expect("a MediaBox") + 11..];
        let media_box: Vec<f64> = media_box[..media_box.find(']').unwrap()]
            .split(' ')
            .map(|v| v.parse().unwrap())
            .collect();
        assert!(
            (media_box[2] - 252.0).abs() < 1e-3,
            "{stem}.pdf: {media_box:?}"
        );
        assert!(text.contains("/FontFile2") && text.contains("DejaVuSans"));
        // 3.5 in at 300 dpi; as tall as the SVG says.
        let (width, height) = png_size(&std::fs::read(dir.join(format!("{stem}.png"))).unwrap());
        assert_eq!(width, 1050, "{stem}.png");
        let svg = read(dir.join(format!("{stem}.svg")));
        let root = elements(&svg, "svg")[0];
        let height_mm: f64 = attribute(root, "height")
            .unwrap()
            .trim_end_matches("mm")
            .parse()
            .unwrap();
        let expected = height_mm / 25.4 * 300.0;
        assert!(
            (f64::from(height) - expected).abs() <= 1.0,
            "{stem}.png: {height} px tall, the SVG {expected} px"
        );
    }

    // `[output] figures` (here through --set) and figure_dpi; the SVGs and PDFs of the run
    // before are removed, not left to pass for this run's.
    run(
        &dir,
        "reverse.toml",
        &[
            "stop.t_end=8",
            "output.figures=[\"png\"]",
            "output.figure_dpi=96",
        ],
    );
    for stem in stems {
        assert!(!dir.join(format!("{stem}.svg")).exists(), "{stem}.svg kept");
        assert!(!dir.join(format!("{stem}.pdf")).exists(), "{stem}.pdf kept");
        let (width, _) = png_size(&std::fs::read(dir.join(format!("{stem}.png"))).unwrap());
        assert_eq!(
            width, 820,
            "{stem}.png: a screen figure at 96 dpi is 820 px"
        );
    }
    let resolved = read(dir.join("scenario.toml"));
    assert!(
        resolved.contains("figures = [\"png\"]") && resolved.contains("figure_dpi = 96"),
        "{resolved}"
    );

    // Bad formats and resolutions are refused before the run, naming the key.
    for (args, expected) in [
        (
            vec!["--set", "output.figures=[\"jpg\"]"],
            "unknown value \"jpg\" for output.figures, expected one of \"svg\", \"pdf\", \"png\"",
        ),
        (
            vec!["--set", "output.figures=[\"pdf\", \"pdf\"]"],
            "`pdf` is listed twice",
        ),
        (
            vec!["--set", "output.figure_dpi=5"],
            "output.figure_dpi = 5: must be in [10, 1200] dots per inch",
        ),
        (
            vec!["--set", "output.figures=\"svg\""],
            "invalid type: string \"svg\", expected a sequence",
        ),
        (
            vec!["--figures", "svg,svg"],
            "--figures: `svg` is listed twice",
        ),
        (
            vec!["--figures", "jpg"],
            "invalid value 'jpg' for '--figures",
        ),
    ] {
        let output = ttmr()
            .arg("run")
            .arg(scenario("reverse.toml"))
            .arg("--out")
            .arg(&*dir)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        let message = stderr(&output);
        assert!(message.contains(expected), "{args:?}: {message}");
    }
}

#[test]
fn a_fit_writes_its_residual_figure_in_the_formats_of_its_base_scenario() {
    let dir = temp_dir("figures", "fit");
    // A log of the run itself: the fit starts at the truth and converges at once.
    run(
        &dir.join("log"),
        "reverse.toml",
        &[
            "stop.t_end=3",
            "output.figures=[\"pdf\"]",
            "output.figure_width=0.0889",
            "output.replay=false",
        ],
    );
    std::fs::write(
        dir.join("fit.toml"),
        "base = \"log/scenario.toml\"\nlogs = [\"log/trajectory.csv\"]\n\n\
         [[parameters]]\nkey = \"vehicle.trailer.body_mass\"\n\n\
         [noise]\nx_q = 0.01\ny_q = 0.01\nhitch_angle = 0.0087\n",
    )
    .unwrap();
    let out = dir.join("fit");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("residuals.svg"), "<svg>an earlier fit's</svg>").unwrap();
    let output = ttmr()
        .arg("fit")
        .arg(dir.join("fit.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_success(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("(fit.json, fitted.toml, residuals.pdf)"),
        "{stdout}"
    );
    let pdf = std::fs::read(out.join("residuals.pdf")).unwrap();
    assert!(pdf.starts_with(b"%PDF-"));
    assert!(String::from_utf8_lossy(&pdf).contains("/MediaBox [0 0 252"));
    assert!(
        !out.join("residuals.svg").exists(),
        "the earlier fit's figure is kept"
    );
}
