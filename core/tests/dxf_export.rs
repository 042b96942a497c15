//! The DXF export read back with an independent reader (the `dxf` crate): the three layers with the kinds'
//! colours, one polyline per drawable path on its kind's layer, the points at true size in mm with y flipped.

use dxf::entities::EntityType;
use dxf::Drawing;
use foldmold_core::export::{dxf as dxf_export, SHEET_GAP_MM};
use foldmold_core::pattern::{PathKind, Pattern};
use foldmold_core::settings::Settings;
use std::collections::BTreeMap;

/// A polyline as read back: closed or not, and its points.
type Polyline = (bool, Vec<[f64; 2]>);

fn pattern() -> Pattern {
    let obj = foldmold_core::primitives::uv_sphere(45.0, 24, 12).to_obj("sphere");
    let settings = Settings {
        sheet: "200x160".into(),
        ..Settings::default()
    };
    foldmold_core::generate("sphere.obj", obj.as_bytes(), &settings)
        .expect("the sphere unfolds")
        .pattern
}

fn read(text: &str) -> Drawing {
    Drawing::load(&mut text.as_bytes()).expect("the dxf crate reads the file")
}

#[test]
fn layers_colours_entity_counts_and_coordinates_match_the_pattern() {
    let p = pattern();
    assert!(
        p.pages >= 2,
        "the test wants several sheets, got {}",
        p.pages
    );
    let text = dxf_export::document(&p);
    let drawing = read(&text);
    assert_eq!(
        drawing.header.default_drawing_units,
        dxf::enums::Units::Millimeters
    );

    let layers: BTreeMap<String, Option<u8>> = drawing
        .layers()
        .map(|l| (l.name.clone(), l.color.index()))
        .collect();
    assert_eq!(layers.get("cut"), Some(&Some(1)), "{layers:?}");
    assert_eq!(layers.get("score"), Some(&Some(3)), "{layers:?}");
    assert_eq!(layers.get("draw"), Some(&Some(5)), "{layers:?}");

    // One polyline per path of the pattern, on its kind's layer, in the same order within a kind.
    let mut read_back: BTreeMap<String, Vec<Polyline>> = BTreeMap::new();
    for e in drawing.entities() {
        let EntityType::Polyline(pl) = &e.specific else {
            panic!("only polylines are written, found {:?}", e.specific);
        };
        let pts = pl
            .vertices()
            .map(|v| [v.location.x, v.location.y])
            .collect();
        read_back
            .entry(e.common.layer.clone())
            .or_default()
            .push((pl.is_closed(), pts));
    }
    let h = p.sheet.height;
    let step = h + SHEET_GAP_MM;
    for kind in [PathKind::Cut, PathKind::Score, PathKind::Draw] {
        let mut expected: Vec<Polyline> = Vec::new();
        for page in 0..p.pages {
            let top = (p.pages - 1 - page) as f64 * step + h;
            for path in p
                .paths_on(page)
                .filter(|q| q.kind == kind && q.points.len() >= 2)
            {
                expected.push((
                    path.closed,
                    path.points.iter().map(|[x, y]| [*x, top - y]).collect(),
                ));
            }
        }
        let got = read_back.remove(kind.as_str()).unwrap_or_default();
        assert!(
            !expected.is_empty() || kind == PathKind::Draw,
            "{kind:?} has paths"
        );
        assert_eq!(got.len(), expected.len(), "{kind:?} polylines");
        for (i, ((gc, gp), (ec, ep))) in got.iter().zip(&expected).enumerate() {
            assert_eq!(gc, ec, "{kind:?} #{i} closed");
            assert_eq!(gp.len(), ep.len(), "{kind:?} #{i} vertices");
            for (g, e) in gp.iter().zip(ep) {
                assert!(
                    (g[0] - e[0]).abs() < 1e-3 && (g[1] - e[1]).abs() < 1e-3,
                    "{kind:?} #{i}: {g:?} vs {e:?}"
                );
            }
        }
    }
    assert!(
        read_back.is_empty(),
        "no other layers have entities: {:?}",
        read_back.keys()
    );

    // Every point is on the drawing: x within the sheet, y within the stack of sheets.
    let total = p.pages as f64 * h + (p.pages - 1) as f64 * SHEET_GAP_MM;
    for e in drawing.entities() {
        if let EntityType::Polyline(pl) = &e.specific {
            for v in pl.vertices() {
                assert!((-1e-6..=p.sheet.width + 1e-6).contains(&v.location.x));
                assert!((-1e-6..=total + 1e-6).contains(&v.location.y));
            }
        }
    }
}

#[test]
fn one_page_alone_sits_on_its_sheet_at_the_origin() {
    let p = pattern();
    let drawing = read(&dxf_export::page(&p, 1));
    let n = drawing.entities().count();
    let expected = p.paths_on(1).filter(|q| q.points.len() >= 2).count();
    assert_eq!(n, expected);
    let first = p
        .paths_on(1)
        .find(|q| q.kind == PathKind::Draw || q.kind == PathKind::Score || q.kind == PathKind::Cut)
        .unwrap();
    // Draws come first, so find the first entity of the first path's layer.
    let e = drawing
        .entities()
        .find(|e| e.common.layer == first.kind.as_str())
        .unwrap();
    let EntityType::Polyline(pl) = &e.specific else {
        panic!()
    };
    let v = pl.vertices().next().unwrap();
    let [x, y] = p.paths_on(1).find(|q| q.kind == first.kind).unwrap().points[0];
    assert!((v.location.x - x).abs() < 1e-3);
    assert!((v.location.y - (p.sheet.height - y)).abs() < 1e-3);
    assert_eq!(read(&dxf_export::page(&p, 99)).entities().count(), 0);
}
