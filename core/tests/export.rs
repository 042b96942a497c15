//! Exporters and the label font, on a small hand-built pattern.

use std::f64::consts::FRAC_PI_2;

use foldmold_core::export::{pdf, png, svg, ExportError};
use foldmold_core::pattern::{
    MaterialInfo, MeshInfo, Path, PathKind, Pattern, Piece, PieceKind, Point2, SheetInfo, SCHEMA,
};
use foldmold_core::text::{box_inside_polygon, stroke_text, text_box, text_width, Align};

const SHEET_W: f64 = 100.0;
const SHEET_H: f64 = 80.0;

fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Point2> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

fn piece(
    id: &str,
    kind: PieceKind,
    page: usize,
    outline: Vec<Point2>,
    holes: Vec<Vec<Point2>>,
) -> Piece {
    Piece {
        id: id.into(),
        kind,
        page,
        outline,
        holes,
        faces: vec![],
        edges: vec![],
        axis: None,
        offset: None,
        to_model: None,
        label: None,
        material: None,
    }
}

fn path(page: usize, kind: PathKind, closed: bool, points: Vec<Point2>) -> Path {
    Path {
        page,
        kind,
        piece: Some(if page == 0 { "A" } else { "R1" }.into()),
        closed,
        points,
    }
}

/// Two 100 × 80 mm pages: on page 0 a 40 mm square island (20..60) with a 10 mm square hole (35..45), a score
/// line at x = 30, a draw mark at y = 10 and a label; on page 1 a rib with a cut outline.
fn sample() -> Pattern {
    let outline = square(20.0, 20.0, 60.0, 60.0);
    let hole = square(35.0, 35.0, 45.0, 45.0);
    let mut paths = vec![
        path(0, PathKind::Score, false, vec![[30.0, 20.0], [30.0, 60.0]]),
        path(0, PathKind::Draw, false, vec![[80.0, 10.0], [90.0, 10.0]]),
    ];
    for stroke in stroke_text("A1", [50.0, 55.0], 4.0, 0.0, Align::Center) {
        paths.push(path(0, PathKind::Draw, false, stroke));
    }
    paths.push(path(0, PathKind::Cut, true, hole.clone()));
    paths.push(path(0, PathKind::Cut, true, outline.clone()));
    paths.push(path(
        1,
        PathKind::Cut,
        true,
        vec![
            [10.0, 10.0],
            [50.123456, 10.0],
            [50.123456, 30.0],
            [10.0, 30.0],
        ],
    ));
    Pattern {
        schema: SCHEMA.into(),
        units: "mm".into(),
        mesh: MeshInfo {
            file: "cube & co.obj".into(),
            vertices: 8,
            faces: 12,
            scale: 1.0,
            offset: 0.0,
            simplified_from: None,
            deviation: None,
        },
        sheet: SheetInfo {
            name: "test".into(),
            width: SHEET_W,
            height: SHEET_H,
            margin: 5.0,
        },
        material: MaterialInfo {
            name: "paper".into(),
            thickness: 0.3,
        },
        pages: 2,
        pieces: vec![
            piece("A", PieceKind::Island, 0, outline, vec![hole]),
            piece(
                "R1",
                PieceKind::Rib,
                1,
                square(10.0, 10.0, 50.123456, 30.0),
                vec![],
            ),
        ],
        paths,
        warnings: vec![],
    }
}

// ---------------------------------------------------------------------------------------------------------- SVG

const INKSCAPE: &str = "http://www.inkscape.org/namespaces/inkscape";

fn ink<'a>(node: roxmltree::Node<'a, '_>, attr: &str) -> Option<&'a str> {
    node.attribute((INKSCAPE, attr))
}

fn layers<'a, 'i>(node: roxmltree::Node<'a, 'i>) -> Vec<roxmltree::Node<'a, 'i>> {
    node.children()
        .filter(|n| n.has_tag_name("g") && ink(*n, "groupmode") == Some("layer"))
        .collect()
}

fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().unwrap())
        .collect()
}

#[test]
fn svg_document_has_one_layer_per_sheet_with_draw_score_cut_sublayers() {
    let text = svg::document(&sample());
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    let sheets = layers(root);
    assert_eq!(
        sheets
            .iter()
            .map(|n| ink(*n, "label").unwrap())
            .collect::<Vec<_>>(),
        ["Sheet 1", "Sheet 2"]
    );
    for sheet in &sheets {
        let subs = layers(*sheet);
        let colours: Vec<_> = subs
            .iter()
            .map(|n| n.attribute("stroke").unwrap())
            .collect();
        assert_eq!(colours, ["#0000ff", "#00ff00", "#ff0000"]);
        for sub in &subs {
            assert_eq!(sub.attribute("fill"), Some("none"));
            assert_eq!(sub.attribute("stroke-width"), Some("0.1"));
            assert!(sub
                .children()
                .filter(|n| n.is_element())
                .all(|n| n.has_tag_name("path") && n.attribute("fill").is_none()));
        }
        let border = sheet.children().find(|n| n.has_tag_name("rect")).unwrap();
        assert!(!["#ff0000", "#00ff00", "#0000ff"].contains(&border.attribute("stroke").unwrap()));
        assert_eq!(border.attribute("fill"), Some("none"));
        assert_eq!(
            (border.attribute("width"), border.attribute("height")),
            (Some("100"), Some("80"))
        );
    }
    // Page 0 has 1 score, 1 mark + label strokes (A: 2, 1: 2) as draws, and two cuts.
    let count = |sheet: usize, layer: usize| {
        layers(sheets[sheet])[layer]
            .children()
            .filter(|n| n.is_element())
            .count()
    };
    assert_eq!((count(0, 0), count(0, 1), count(0, 2)), (5, 1, 2));
    assert_eq!((count(1, 0), count(1, 1), count(1, 2)), (0, 0, 1));
}

#[test]
fn svg_document_is_true_size_in_mm_with_sheets_stacked_10mm_apart() {
    let text = svg::document(&sample());
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("width"), Some("100mm"));
    assert_eq!(root.attribute("height"), Some("170mm"));
    assert_eq!(root.attribute("viewBox"), Some("0 0 100 170"));
    let sheets = layers(root);
    assert_eq!(sheets[0].attribute("transform"), None);
    assert_eq!(sheets[1].attribute("transform"), Some("translate(0,90)"));
}

#[test]
fn svg_page_is_one_sheet_with_its_viewbox_equal_to_the_sheet() {
    let text = svg::page(&sample(), 1);
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("viewBox"), Some("0 0 100 80"));
    assert_eq!(
        (root.attribute("width"), root.attribute("height")),
        (Some("100mm"), Some("80mm"))
    );
    let sheets = layers(root);
    assert_eq!(sheets.len(), 1);
    assert_eq!(ink(sheets[0], "label"), Some("Sheet 2"));
    assert_eq!(sheets[0].attribute("transform"), None);
}

#[test]
fn svg_paths_are_at_their_pattern_coordinates_with_four_decimals() {
    let text = svg::document(&sample());
    let doc = roxmltree::Document::parse(&text).unwrap();
    let sheets = layers(doc.root_element());
    let cuts0: Vec<_> = layers(sheets[0])[2]
        .children()
        .filter(|n| n.is_element())
        .collect();
    assert_eq!(
        cuts0[1].attribute("d"),
        Some("M20 20 L60 20 L60 60 L20 60 Z")
    );
    assert_eq!(cuts0[1].attribute("data-piece"), Some("A"));
    let score = layers(sheets[0])[1]
        .children()
        .find(|n| n.is_element())
        .unwrap();
    assert_eq!(
        score.attribute("d"),
        Some("M30 20 L30 60"),
        "an open path is not closed"
    );
    let rib = layers(sheets[1])[2]
        .children()
        .find(|n| n.is_element())
        .unwrap();
    let d = rib.attribute("d").unwrap();
    assert_eq!(d, "M10 10 L50.1235 10 L50.1235 30 L10 30 Z");
    // In document coordinates, sheet 2's rib corner is 90 mm lower.
    let shift = numbers(sheets[1].attribute("transform").unwrap());
    let pts = numbers(d);
    assert_eq!([pts[2] + shift[0], pts[3] + shift[1]], [50.1235, 100.0]);
}

#[test]
fn svg_output_is_deterministic_and_escapes_names() {
    let p = sample();
    let a = svg::document(&p);
    assert_eq!(a, svg::document(&p.clone()));
    assert!(a.contains("cube &amp; co.obj"));
}

// ---------------------------------------------------------------------------------------------------------- PDF

const PT: f64 = 72.0 / 25.4;

fn find_all(hay: &[u8], needle: &[u8]) -> Vec<usize> {
    hay.windows(needle.len())
        .enumerate()
        .filter(|(_, w)| *w == needle)
        .map(|(i, _)| i)
        .collect()
}

fn pdf_text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn pdf_has_one_page_per_sheet_with_the_sheet_as_mediabox_in_points() {
    let bytes = pdf::document(&sample());
    assert!(bytes.starts_with(b"%PDF-"));
    assert!(pdf_text(&bytes).trim_end().ends_with("%%EOF"));
    let text = pdf_text(&bytes);
    let pages = find_all(&bytes, b"/Type /Page")
        .into_iter()
        .filter(|&i| bytes[i + 11] != b's')
        .count();
    assert_eq!(pages, 2);
    assert!(text.contains("/Count 2"));
    let boxes: Vec<Vec<f64>> = text
        .match_indices("/MediaBox [")
        .map(|(i, m)| {
            let rest = &text[i + m.len()..];
            numbers(&rest[..rest.find(']').unwrap()])
        })
        .collect();
    assert_eq!(boxes.len(), 2);
    for b in boxes {
        assert_eq!(b.len(), 4);
        assert_eq!(&b[..2], &[0.0, 0.0]);
        assert!(
            (b[2] - SHEET_W * PT).abs() < 1e-3 && (b[3] - SHEET_H * PT).abs() < 1e-3,
            "{b:?}"
        );
    }
}

/// The operator lines of the uncompressed content streams, in order.
fn content_ops(bytes: &[u8]) -> Vec<Vec<String>> {
    let text = pdf_text(bytes);
    text.match_indices("stream\n")
        .filter(|(i, _)| !text[..*i].ends_with("end"))
        .map(|(i, m)| {
            let body = &text[i + m.len()..];
            body[..body.find("endstream").unwrap()]
                .lines()
                .map(str::to_string)
                .collect()
        })
        .collect()
}

#[test]
fn pdf_paths_are_flipped_to_look_like_the_sheet_in_the_three_colours() {
    let ops = content_ops(&pdf::document(&sample()));
    assert_eq!(ops.len(), 2);
    let page0 = &ops[0];
    assert!(page0.contains(&"0.25 w".to_string()));
    let colours: Vec<_> = page0
        .iter()
        .filter(|l| l.ends_with(" RG"))
        .cloned()
        .collect();
    assert_eq!(colours, ["0 0 1 RG", "0 1 0 RG", "1 0 0 RG"]);
    // The square's top-left corner (20, 20) mm is 60 mm above the page's bottom.
    let moves: Vec<Vec<f64>> = page0
        .iter()
        .filter(|l| l.ends_with(" m"))
        .map(|l| numbers(l))
        .collect();
    let want = [20.0 * PT, 60.0 * PT];
    assert!(
        moves
            .iter()
            .any(|m| (m[0] - want[0]).abs() < 1e-3 && (m[1] - want[1]).abs() < 1e-3),
        "{moves:?}"
    );
    // Two closed cuts on page 0, one on page 1; the open score and draws are not closed.
    assert_eq!(page0.iter().filter(|l| *l == "h").count(), 2);
    assert_eq!(ops[1].iter().filter(|l| *l == "h").count(), 1);
    assert_eq!(ops[1].iter().filter(|l| l.ends_with(" RG")).count(), 1);
}

#[test]
fn pdf_kinds_are_optional_content_layers() {
    let bytes = pdf::document(&sample());
    let text = pdf_text(&bytes);
    assert!(text.contains("/OCProperties"));
    assert_eq!(find_all(&bytes, b"/Type /OCG").len(), 3);
    for name in ["draw", "score", "cut"] {
        assert!(text.contains(&format!("/Name ({name})")), "layer {name}");
    }
    let ops = content_ops(&bytes);
    let marked = |page: &Vec<String>| {
        page.iter()
            .filter(|l| l.starts_with("/OC /") && l.ends_with(" BDC"))
            .cloned()
            .collect::<Vec<_>>()
    };
    assert_eq!(
        marked(&ops[0]),
        ["/OC /draw BDC", "/OC /score BDC", "/OC /cut BDC"]
    );
    assert_eq!(marked(&ops[1]), ["/OC /cut BDC"]);
    for page in &ops {
        assert_eq!(
            page.iter().filter(|l| *l == "EMC").count(),
            marked(page).len()
        );
    }
}

#[test]
fn pdf_output_is_deterministic() {
    assert_eq!(pdf::document(&sample()), pdf::document(&sample()));
}

// ---------------------------------------------------------------------------------------------------------- PNG

fn rgb(pixmap: &tiny_skia::Pixmap, x: u32, y: u32) -> [u8; 3] {
    let c = pixmap.pixel(x, y).unwrap();
    [c.red(), c.green(), c.blue()]
}

/// 254 dpi is 10 px per mm; sheet 0 starts at (10, 10) mm in the image.
fn at(x_mm: f64, y_mm: f64) -> (u32, u32) {
    (((x_mm + 10.0) * 10.0) as u32, ((y_mm + 10.0) * 10.0) as u32)
}

#[test]
fn png_lays_sheets_side_by_side_at_the_resolution_asked() {
    let image = tiny_skia::Pixmap::decode_png(&png::render(&sample(), 254.0).unwrap()).unwrap();
    assert_eq!((image.width(), image.height()), (2300, 1000));
    let one = tiny_skia::Pixmap::decode_png(&png::page_png(&sample(), 1, 96.0).unwrap()).unwrap();
    assert_eq!((one.width(), one.height()), (378, 303));
}

#[test]
fn png_colours_lines_fills_pieces_and_leaves_holes_and_paper_white() {
    let image = tiny_skia::Pixmap::decode_png(&png::render(&sample(), 254.0).unwrap()).unwrap();
    let px = |x: f64, y: f64| {
        let (x, y) = at(x, y);
        rgb(&image, x, y)
    };
    let red = px(20.0, 50.0);
    assert!(
        red[0] > 200 && red[1] < 60 && red[2] < 60,
        "cut line {red:?}"
    );
    let green = px(30.0, 27.0);
    assert!(
        green[1] > 200 && green[0] < 60 && green[2] < 60,
        "score line {green:?}"
    );
    let blue = px(85.0, 10.0);
    assert!(
        blue[2] > 200 && blue[0] < 60 && blue[1] < 60,
        "draw line {blue:?}"
    );
    let fill = px(50.0, 25.0);
    assert!(
        fill.iter().all(|&c| c > 200) && fill != [255, 255, 255],
        "island fill {fill:?}"
    );
    assert_eq!(px(40.0, 40.0), [255, 255, 255], "the hole is not filled");
    assert_eq!(px(90.0, 70.0), [255, 255, 255], "paper away from lines");
    let gap = px(105.0, 40.0);
    assert!(
        gap != [255, 255, 255] && gap.iter().all(|&c| c > 150),
        "background between sheets {gap:?}"
    );
    // Sheet 1 starts 110 mm to the right; its rib's cut line at y = 10 is red.
    let rib = px(110.0 + 30.0, 10.0);
    assert!(rib[0] > 200 && rib[1] < 60, "rib cut {rib:?}");
}

#[test]
fn png_lines_are_at_least_one_pixel_wide_at_low_resolution() {
    let image = tiny_skia::Pixmap::decode_png(&png::page_png(&sample(), 0, 20.0).unwrap()).unwrap();
    // 20 dpi: the score at x = 30 mm is at 23.6 px; some pixel of that column must be clearly green.
    let y = (40.0 * 20.0 / 25.4) as u32;
    let greenest = (22..26)
        .map(|x| rgb(&image, x, y))
        .map(|[r, g, _]| i32::from(g) - i32::from(r))
        .max()
        .unwrap();
    assert!(greenest > 100, "{greenest}");
}

#[test]
fn png_refuses_bad_resolutions_huge_images_and_missing_pages() {
    let p = sample();
    assert!(matches!(png::render(&p, 5.0), Err(ExportError::Dpi { .. })));
    assert!(matches!(
        png::render(&p, 1500.0),
        Err(ExportError::Dpi { .. })
    ));
    assert!(matches!(
        png::render(&p, f64::NAN),
        Err(ExportError::Dpi { .. })
    ));
    assert!(matches!(
        png::page_png(&p, 2, 96.0),
        Err(ExportError::NoSuchPage { page: 2, pages: 2 })
    ));
    let mut big = p.clone();
    big.sheet.width = 5000.0; // 5 m at 100 dpi is 19 685 px.
    let err = png::page_png(&big, 0, 100.0).unwrap_err();
    assert!(matches!(err, ExportError::TooLarge { .. }));
    assert!(err.to_string().contains("lower the resolution"), "{err}");
    let mut area = p.clone();
    area.sheet.width = 1200.0;
    area.sheet.height = 1200.0; // 14 173 px square: each side fits, the area does not.
    assert!(matches!(
        png::page_png(&area, 0, 300.0),
        Err(ExportError::TooLarge { .. })
    ));
    let mut none = p;
    none.pages = 0;
    assert!(matches!(
        png::render(&none, 96.0),
        Err(ExportError::NoPages)
    ));
}

// --------------------------------------------------------------------------------------------------------- text

fn inside_quad(p: Point2, q: &[Point2; 4], tol: f64) -> bool {
    let sides: Vec<f64> = (0..4)
        .map(|k| {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / len
        })
        .collect();
    sides.iter().all(|s| *s >= -tol) || sides.iter().all(|s| *s <= tol)
}

fn bounds(lines: &[Vec<Point2>]) -> [f64; 4] {
    lines
        .iter()
        .flatten()
        .fold([f64::MAX, f64::MAX, f64::MIN, f64::MIN], |b, p| {
            [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ]
        })
}

#[test]
fn glyph_strokes_stay_inside_the_advertised_box_at_any_angle() {
    let texts = [
        "0123456789",
        "ABCDEFGHIJKLM",
        "NOPQRSTUVWXYZ",
        "-./# ",
        "x1a?\u{2603}",
    ];
    for text in texts {
        for angle in [0.0, 0.7, FRAC_PI_2, -2.5] {
            for align in [Align::Left, Align::Center, Align::Right, Align::Middle] {
                let corners = text_box(text, [40.0, 30.0], 3.5, angle, align);
                let lines = stroke_text(text, [40.0, 30.0], 3.5, angle, align);
                assert!(!lines.is_empty());
                for p in lines.iter().flatten() {
                    assert!(
                        inside_quad(*p, &corners, 1e-9),
                        "{text:?} at {angle}: {p:?} outside {corners:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn upright_text_has_its_top_above_the_baseline() {
    let lines = stroke_text("L", [10.0, 20.0], 5.0, 0.0, Align::Left);
    assert_eq!(
        lines,
        vec![vec![
            [10.0, 15.0],
            [10.0, 20.0],
            [10.0 + 5.0 * 5.0 / 8.0, 20.0]
        ]]
    );
}

#[test]
fn text_width_grows_with_length_and_scales_with_height() {
    assert_eq!(text_width("", 5.0), 0.0);
    assert_eq!(text_width("AB", 8.0), 12.0);
    let widths: Vec<f64> = (1..6).map(|n| text_width(&"8".repeat(n), 4.0)).collect();
    assert!(widths.windows(2).all(|w| w[1] > w[0]), "{widths:?}");
    assert!((text_width("12", 6.0) - 2.0 * text_width("12", 3.0)).abs() < 1e-12);
}

#[test]
fn centred_text_is_centred_on_its_origin() {
    let b = bounds(&stroke_text("AB", [50.0, 50.0], 8.0, 0.0, Align::Center));
    assert_eq!(b, [44.0, 42.0, 56.0, 50.0]);
    let m = bounds(&stroke_text("AB", [50.0, 50.0], 8.0, 0.0, Align::Middle));
    assert_eq!(m, [44.0, 46.0, 56.0, 54.0]);
}

#[test]
fn unknown_characters_are_drawn_as_a_box_without_panicking() {
    for text in ["€", "\u{0}", "✓✓", "ß", "İ"] {
        let lines = stroke_text(text, [0.0, 0.0], 4.0, 0.3, Align::Center);
        assert_eq!(
            lines.len(),
            text.chars().count(),
            "{text:?}: one box per character"
        );
        assert_eq!(lines[0].len(), 5, "{text:?}: a closed box");
    }
    assert!(stroke_text("A", [0.0, 0.0], f64::NAN, 0.0, Align::Left).is_empty());
    assert!(stroke_text("A", [0.0, 0.0], -1.0, 0.0, Align::Left).is_empty());
}

#[test]
fn text_turned_90_degrees_runs_down_the_page_with_its_top_to_the_right() {
    let lines = stroke_text("AB", [50.0, 50.0], 10.0, FRAC_PI_2, Align::Left);
    let b = bounds(&lines);
    let expect = [50.0, 50.0, 60.0, 65.0];
    for (got, want) in b.iter().zip(expect) {
        assert!((got - want).abs() < 1e-9, "{b:?}");
    }
    let corners = text_box("AB", [50.0, 50.0], 10.0, FRAC_PI_2, Align::Left);
    let want = [[50.0, 50.0], [50.0, 65.0], [60.0, 65.0], [60.0, 50.0]];
    for (c, w) in corners.iter().zip(want) {
        assert!(
            (c[0] - w[0]).abs() < 1e-9 && (c[1] - w[1]).abs() < 1e-9,
            "{corners:?}"
        );
    }
}

#[test]
fn a_label_box_fits_a_piece_only_when_it_is_inside() {
    let piece = square(20.0, 20.0, 60.0, 60.0);
    let fits = text_box("A1", [40.0, 28.0], 4.0, 0.0, Align::Center);
    assert!(box_inside_polygon(&fits, &piece));
    let sticks_out = text_box("A12345678", [55.0, 28.0], 4.0, 0.0, Align::Center);
    assert!(!box_inside_polygon(&sticks_out, &piece));
}

// ------------------------------------------------------------------------------------------------- bad input

#[test]
fn unusable_paths_are_left_out_of_every_exporter() {
    let clean = sample();
    let mut broken = sample();
    broken.paths.push(path(
        0,
        PathKind::Cut,
        true,
        vec![[f64::NAN, 1.0], [2.0, 3.0], [4.0, 5.0]],
    ));
    broken
        .paths
        .push(path(0, PathKind::Cut, false, vec![[2.0, 3.0]]));
    broken.paths.push(path(1, PathKind::Score, false, vec![]));
    broken
        .paths
        .push(path(7, PathKind::Cut, false, vec![[1.0, 1.0], [2.0, 2.0]]));
    broken.pieces.push(piece(
        "Z",
        PieceKind::Island,
        0,
        vec![],
        vec![vec![[1.0, f64::INFINITY]]],
    ));
    assert_eq!(svg::document(&broken), svg::document(&clean));
    assert_eq!(
        content_ops(&pdf::document(&broken)),
        content_ops(&pdf::document(&clean))
    );
    assert_eq!(
        png::render(&broken, 50.0).unwrap(),
        png::render(&clean, 50.0).unwrap()
    );
}

#[test]
fn a_bad_sheet_size_is_refused_with_a_clear_message() {
    let mut p = sample();
    p.sheet.width = 0.0;
    let err = png::render(&p, 96.0).unwrap_err();
    assert_eq!(
        err,
        ExportError::BadSheet {
            width: 0.0,
            height: SHEET_H
        }
    );
    assert!(err.to_string().contains("not a positive size"), "{err}");
}

// ------------------------------------------------------------------------------------------------ end to end

#[test]
fn a_generated_pattern_exports_every_path_on_every_page() {
    let mesh = foldmold_core::primitives::cylinder(60.0, 250.0, 48).to_obj("export test");
    let settings = foldmold_core::settings::Settings::default();
    let p = foldmold_core::generate("cylinder.obj", mesh.as_bytes(), &settings)
        .unwrap()
        .pattern;
    assert!(
        p.pages >= 2,
        "the test wants several pages, got {}",
        p.pages
    );

    let text = svg::document(&p);
    let doc = roxmltree::Document::parse(&text).unwrap();
    let sheets = layers(doc.root_element());
    assert_eq!(sheets.len(), p.pages);
    for (page, sheet) in sheets.iter().enumerate() {
        for (layer, kind) in
            layers(*sheet)
                .iter()
                .zip([PathKind::Draw, PathKind::Score, PathKind::Cut])
        {
            let want = p.paths_on(page).filter(|q| q.kind == kind).count();
            assert_eq!(
                layer.children().filter(|n| n.has_tag_name("path")).count(),
                want,
                "page {page} {kind:?}"
            );
        }
    }

    let ops = content_ops(&pdf::document(&p));
    assert_eq!(ops.len(), p.pages);
    for (page, page_ops) in ops.iter().enumerate() {
        let closed = p.paths_on(page).filter(|q| q.closed).count();
        assert_eq!(
            page_ops.iter().filter(|l| *l == "h").count(),
            closed,
            "page {page}"
        );
        let starts = p.paths_on(page).count();
        assert_eq!(
            page_ops.iter().filter(|l| l.ends_with(" m")).count(),
            starts,
            "page {page}"
        );
    }

    let image = tiny_skia::Pixmap::decode_png(&png::render(&p, 30.0).unwrap()).unwrap();
    let (w, h) = (
        p.pages as f64 * p.sheet.width + (p.pages + 1) as f64 * 10.0,
        p.sheet.height + 20.0,
    );
    assert_eq!(
        (image.width(), image.height()),
        (png::pixels(w, 30.0) as u32, png::pixels(h, 30.0) as u32)
    );
}
