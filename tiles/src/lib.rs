//! FoldMold's joinery tile designs, embedded at build time.
//!
//! Each tile is an SVG file in this folder, drawn in mm in a unit cell along the x axis: a path `id="edge"`
//! marks the edge line from its start to its end, a path `id="outline"` is the feature's cut line from the edge's
//! start to its end (outward is negative y), and closed paths whose id starts with `hole` are cut inside.
//! `joints.toml` names the joint kinds: a tile sequence for one mating edge and its mate's sequence.
//! `foldmold-core` parses them (with usvg); a folder given at run time can replace or extend them.
#![deny(missing_docs)]

/// The tile files: (name without `.svg`, SVG text).
pub const TILES: &[(&str, &str)] = &[
    ("gap", include_str!("../gap.svg")),
    ("pin", include_str!("../pin.svg")),
    ("slot", include_str!("../slot.svg")),
    ("space", include_str!("../space.svg")),
    ("tooth", include_str!("../tooth.svg")),
];

/// The joint kinds: `joints.toml`.
pub const JOINTS: &str = include_str!("../joints.toml");
